"""One call from an instruction in a scene to a saved motion: the API the CLI, the viewer
and the evaluation share.

``Synthesizer(checkpoint)`` loads a model once; ``.prepare(scene_source)`` builds a
:class:`SceneContext` (scene, SSO, SDF, navigation) once per scene; ``.rollout(ctx, text,
start)`` plans the instruction and returns the :class:`~ssomotion.synthesis.rollout.Rollout`
(an event iterator); :func:`save_motion` writes the result.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from ssomotion.errors import InputFileError, SSOMotionError
from ssomotion.io import save_npz
from ssomotion.occupancy import BodyFrame, SceneOccupancy
from ssomotion.scene import Scene
from ssomotion.synthesis.rollout import Rollout, RolloutConfig, RolloutResult

log = logging.getLogger(__name__)

ASSETS = Path(__file__).resolve().parents[2] / "assets"
#: The checkpoint shipped with the project (see assets/checkpoints/MODEL_CARD.md).
DEFAULT_CHECKPOINT = ASSETS / "checkpoints" / "ssomotion_small_control.pt"


@dataclass
class SceneContext:
    """A scene prepared for synthesis (built once, reused across rollouts)."""

    name: str
    scene: Scene | None
    occ: SceneOccupancy
    sdf: object
    floor_z: float
    planner: object


@dataclass
class Synthesizer:
    """A loaded model and body, ready to roll out instructions in scenes.

    Args:
        checkpoint: a control-stage checkpoint (default: the shipped one).
        body_model_path: licensed SMPL-X folder, or None for the checkpoint's body
            (the built-in mannequin for the shipped checkpoint).
    """

    checkpoint: Path | None = None
    body_model_path: str | None = None
    device: str = "cpu"
    model: object = field(init=False, repr=False)

    def __post_init__(self) -> None:
        from ssomotion.body import BodyModel
        from ssomotion.model.checkpoint import load_model
        from ssomotion.model.diffusion import GaussianDiffusion
        from ssomotion.semantics.table import default_table

        path = Path(self.checkpoint) if self.checkpoint is not None else DEFAULT_CHECKPOINT
        if not path.is_file():
            hint = ("the shipped checkpoint is missing; train one with `ssomotion train base` then "
                    "`ssomotion train control`, or pass --checkpoint") if self.checkpoint is None else "no such checkpoint"
            raise InputFileError(path, hint)
        self.checkpoint = path
        self.model, self.ckpt = load_model(path, default_table(), device=self.device)
        self.model.eval()
        self.diffusion = GaussianDiffusion(self.ckpt.diffusion_cfg)
        self.body = BodyModel(self.body_model_path)

    def describe(self) -> str:
        return f"{self.checkpoint.name} ({self.ckpt.stage}, step {self.ckpt.step}; body: {self.body.describe()})"

    def prepare(self, source: str | Path | None = None, format: str = "auto") -> SceneContext:
        """Load/voxelise ``source`` (a scene file, an SSO, or None for the demo room)."""
        return prepare_scene(source, format, self.body)

    def rollout(self, ctx: SceneContext, instruction: str, start: Sequence[float] | None = None,
                config: RolloutConfig = RolloutConfig()) -> tuple[Rollout, list]:
        """Plan ``instruction`` from ``start`` = (x, y, heading_deg) (default: a walkable
        spot chosen by the planner, the demo stand pose in the demo room) and return the
        rollout (an event iterator) with its plan."""
        from ssomotion.synthesis.targets import standing_params

        x, y, h = start if start is not None else default_start(ctx)
        x, y = free_start(ctx, x, y)
        frame = BodyFrame.from_heading_deg([x, y, ctx.floor_z + 0.93], h)
        plan = ctx.planner.plan(_parse(instruction, ctx, (x, y)), frame)
        start_params = standing_params(self.body, (x, y), h, ctx.floor_z)
        ro = Rollout(self.model, self.diffusion, self.body, ctx.occ, plan, start_params, config,
                     sdf=ctx.sdf if config.guidance else None, floor_z=ctx.floor_z)
        return ro, plan


def _parse(text: str, ctx: SceneContext, origin_xy):
    from ssomotion.synthesis.instructions import parse_instructions

    return parse_instructions(text, ctx.planner.catalog, origin_xy=origin_xy)


def prepare_scene(source: str | Path | None, format: str, body) -> SceneContext:
    from ssomotion.occupancy import voxelize
    from ssomotion.occupancy.sources import is_sso_path, occupancy_from_path
    from ssomotion.scene import load_scene
    from ssomotion.scene.rooms import demo_room

    if source is None:
        scene = demo_room()
        occ = voxelize(scene)
    elif is_sso_path(Path(source)) or format == "sso":
        scene, occ = None, occupancy_from_path(source, "sso")
    else:
        scene = load_scene(source, format=format)
        occ = voxelize(scene)
    name = scene.name if scene is not None else (occ.name or Path(source).stem)
    return scene_context(scene, occ, body, name)


def scene_context(scene: Scene | None, occ: SceneOccupancy, body, name: str | None = None) -> SceneContext:
    """A :class:`SceneContext` of an already loaded scene (or SSO alone) and its occupancy."""
    from ssomotion.model.sdf import SceneSDF
    from ssomotion.synthesis.navigation import floor_height
    from ssomotion.synthesis.plan import Planner

    sdf = SceneSDF.from_occupancy(occ)
    planner = Planner(scene, occ, body, sdf=sdf.query)
    name = name or (scene.name if scene is not None else occ.name)
    return SceneContext(name, scene, occ, sdf, floor_height(occ), planner)


def free_start(ctx: SceneContext, x: float, y: float) -> tuple[float, float]:
    """``(x, y)`` if a body can stand there, else the nearest walkable spot (with a warning)."""
    spot, dist = ctx.planner.navigator.map("loose").nearest((x, y))
    if dist > 0:
        log.warning("start (%.2f, %.2f) is inside furniture or off the floor; moved %.2f m to the nearest free spot "
                    "(%.2f, %.2f)", x, y, dist, spot[0], spot[1])
    return float(spot[0]), float(spot[1])


def default_start(ctx: SceneContext) -> tuple[float, float, float]:
    """The demo room's stand pose, else the walkable cell nearest the scene centre."""
    from ssomotion.scene.rooms import DEMO_STAND_POSE

    if ctx.name == "demo_room":
        return DEMO_STAND_POSE
    nav = ctx.planner.navigator
    centre = ctx.occ.min_bound[:2] + ctx.occ.grid_size[:2] * ctx.occ.voxel_size / 2
    xy, _ = nav.map("loose").nearest(centre)
    return float(xy[0]), float(xy[1]), 0.0


def save_motion(path: str | Path, result: RolloutResult, body, *, instruction: str, scene: str, seed: int,
                checkpoint: str | Path | None, sample: int = 0) -> Path:
    """Write the motion ``.npz``: ``params (T, 69)``, ``joints (T, 22, 3)`` world, ``fps``,
    ``action (T,)`` names, ``task (T,)``, ``instruction``, ``scene``, ``seed``, ``checkpoint``,
    ``body_model``; with several samples also ``samples (B, T, 69)`` (atomic)."""
    from ssomotion.body.motion import Motion

    params = result.params[sample]
    joints = Motion(params).joints(body).astype(np.float32)
    extra = {"samples": result.params} if result.params.shape[0] > 1 else {}
    return save_npz(path, params=params, joints=joints, fps=np.int64(result.fps), action=np.array(result.actions),
                    task=result.tasks.astype(np.int64), instruction=np.array(instruction), scene=np.array(scene),
                    seed=np.int64(seed), checkpoint=np.array(str(checkpoint or "")),
                    body_model=np.array(body.describe()), timeouts=np.array(result.timeouts, np.int64), **extra)


def check_instruction(text: str) -> str:
    text = (text or "").strip()
    if not text:
        raise SSOMotionError("empty instruction; e.g. \"walk to the sofa, then sit on it\"")
    return text
