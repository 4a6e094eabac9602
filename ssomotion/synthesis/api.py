"""One call from an instruction in a scene to a saved motion: the API the CLI, the viewer
and the evaluation share.

``Synthesizer(checkpoint)`` loads a model once; ``.prepare(scene_source)`` builds a
:class:`SceneContext` (scene, SSO, SDF, navigation) once per scene; ``.rollout(ctx, text,
start)`` plans the instruction and returns the :class:`~ssomotion.synthesis.rollout.Rollout`
(an event iterator); ``.events(ctx, text, start)`` is the same as one lazy stream of
:mod:`~ssomotion.synthesis.events`, the plan's paths first (what the viewer consumes);
:func:`run_rollout` runs a rollout to the end with a progress bar per round;
:func:`save_motion` writes the result.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

import numpy as np

from ssomotion.errors import InputFileError, SSOMotionError
from ssomotion.occupancy import BodyFrame, SceneOccupancy
from ssomotion.paths import asset_path
from ssomotion.scene import Scene
from ssomotion.semantics.vocab import GLOBAL, Vocabulary
from ssomotion.synthesis.events import Event, RolloutResult
from ssomotion.synthesis.rollout import Rollout, RolloutConfig

log = logging.getLogger(__name__)

#: The checkpoint shipped with the project (see assets/checkpoints/MODEL_CARD.md), found by
#: :func:`ssomotion.paths.asset_path` ($SSOMOTION_ASSETS, the package data, the checkout).
DEFAULT_CHECKPOINT = asset_path("checkpoints/ssomotion_small_control.pt")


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
        from ssomotion.model.checkpoint import build_model, read_checkpoint
        from ssomotion.model.diffusion import GaussianDiffusion
        from ssomotion.semantics.table import default_table

        path = Path(self.checkpoint) if self.checkpoint is not None else DEFAULT_CHECKPOINT
        if not path.is_file():
            hint = ("the shipped checkpoint is missing; train one with `ssomotion train base` then "
                    "`ssomotion train control`, or pass --checkpoint") if self.checkpoint is None else "no such checkpoint"
            raise InputFileError(path, hint)
        self.checkpoint = path
        self.ckpt = read_checkpoint(path)
        if self.ckpt.model_cfg.control:  # a base model alone never reads the scene's maps
            check_label_table(self.ckpt.table, path)
        self.model = build_model(self.ckpt, default_table(), device=self.device)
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

        if self.ckpt.model_cfg.control:
            # the maps of every SceneOccupancy carry global label ids (other vocabularies are mapped on reading)
            check_label_table(self.ckpt.table, self.checkpoint, GLOBAL)
        x, y, h = start if start is not None else default_start(ctx)
        x, y = free_start(ctx, x, y)
        frame = BodyFrame.from_heading_deg([x, y, ctx.floor_z + 0.93], h)
        plan = ctx.planner.plan(_parse(instruction, ctx, (x, y)), frame)
        start_params = standing_params(self.body, (x, y), h, ctx.floor_z)
        ro = Rollout(self.model, self.diffusion, self.body, ctx.occ, plan, start_params, config,
                     sdf=ctx.sdf if config.guidance else None, floor_z=ctx.floor_z)
        return ro, plan

    def events(self, ctx: SceneContext, instruction: str, start: Sequence[float] | None = None,
               config: RolloutConfig = RolloutConfig()) -> Iterator[Event]:
        """Plan ``instruction`` from ``start`` and roll it out, as one stream of events: the
        plan's walk paths (:meth:`Rollout.paths <ssomotion.synthesis.rollout.Rollout.paths>`,
        :class:`~ssomotion.synthesis.events.PathPlanned`), then the rollout's own. Lazy: the
        planning happens on the first ``next()`` (and its errors are raised there); closing
        the stream closes the rollout."""
        rollout, _ = self.rollout(ctx, instruction, start, config)
        yield from rollout.paths()
        yield from rollout


def check_label_table(table: Mapping[str, Any], where: str | Path, vocab: Vocabulary = GLOBAL) -> None:
    """Raise :class:`InputFileError` unless a checkpoint's label table (``table``, as
    :func:`~ssomotion.model.checkpoint.table_info` records it) is the one the scene's semantic
    maps are looked up in: the maps carry ``vocab`` label ids (a
    :class:`~ssomotion.occupancy.SceneOccupancy` always holds global ids), read through the
    shipped label table (:func:`~ssomotion.semantics.table.default_table`). A checkpoint
    trained with another vocabulary, text encoder or table would read every label as some
    other class."""
    from ssomotion.model.checkpoint import table_info
    from ssomotion.semantics.table import DEFAULT_TABLE, default_table

    lookup = default_table()
    have = {**table_info(lookup), "vocabulary": vocab.name, "vocabulary_hash": vocab.hash}
    keys = ("vocabulary_hash", "encoder", "dim", "num_classes", "embeddings_sha256")
    diff = [k for k in keys if table.get(k) != have[k]]
    if not diff:
        return
    names = {"vocabulary_hash": "vocabulary", "embeddings_sha256": "embeddings", "num_classes": "class count"}
    raise InputFileError(
        where,
        f"label table does not match the scene's ({', '.join(names.get(k, k) for k in diff)} differ): the checkpoint "
        f"was trained with {_describe_table(table)}, but scene semantic maps carry {vocab.name!r} vocabulary ids "
        f"(hash {vocab.hash}) looked up in the {lookup.encoder} {lookup.dim}-d table {DEFAULT_TABLE.name}; "
        "use a checkpoint trained with that table, or retrain (`ssomotion train control`)",
    )


def _describe_table(t: Mapping[str, Any]) -> str:
    return f"the {t.get('encoder')} {t.get('dim')}-d table over vocabulary {t.get('vocabulary')!r} (hash {t.get('vocabulary_hash')})"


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
    """``(x, y, heading degrees)``: :func:`ssomotion.synthesis.navigation.default_start` of the
    scene; raises :class:`SSOMotionError` when it has no walkable floor."""
    from ssomotion.synthesis.navigation import default_start as scene_default_start

    start = scene_default_start(ctx.occ, ctx.name, ctx.planner.navigator)
    if start is None:
        raise SSOMotionError(f"scene {ctx.name!r} has no walkable floor to start on")
    return start


def run_rollout(rollout: Rollout, *, progress: bool = True) -> RolloutResult:
    """Run ``rollout`` to its end and return its result: the loop ``ssomotion synthesize`` and
    ``ssomotion demo`` share.

    With ``progress``, each round gets a tqdm bar of its denoising steps that ends showing
    the frames so far, and a task that hits its round cap says so (all on stderr). On Ctrl-C
    the bar and the rollout are closed, a line says how far it got, and the
    ``KeyboardInterrupt`` goes on up (the CLI exits with 130; nothing has been written).
    """
    import sys

    from tqdm.auto import tqdm

    from ssomotion.synthesis.events import DenoiseStepEvent, Finished, RoundDone, RoundStarted, TaskSwitched

    events = iter(rollout)
    bar = None
    result: RolloutResult | None = None
    rounds = frames = 0
    try:
        for ev in events:
            if isinstance(ev, RoundStarted):
                bar = tqdm(total=rollout.config.steps, desc=f"round {ev.round} ({ev.action})", unit="step",
                           disable=not progress, leave=True, dynamic_ncols=True)
            elif isinstance(ev, DenoiseStepEvent):
                if bar is not None:
                    bar.update(1)
            elif isinstance(ev, RoundDone):
                rounds, frames = ev.round + 1, ev.params.shape[1]
                if bar is not None:
                    bar.set_postfix(frames=frames, refresh=False)
                    bar.close()
                    bar = None
            elif isinstance(ev, TaskSwitched) and ev.reason == "timeout" and progress:
                who = f"sample {ev.sample}: " if rollout.config.num_samples > 1 else ""
                tqdm.write(f"{who}task {ev.task_index} ({rollout.plan[ev.task_index].action}) timed out: "
                           "goal not reached within its round cap", file=sys.stderr)
            elif isinstance(ev, Finished):
                result = ev.result
    except KeyboardInterrupt:
        if bar is not None:
            bar.close()
            bar = None
        tqdm.write(f"interrupted after {rounds} finished round{'s' if rounds != 1 else ''} ({frames} frames); "
                   "nothing written", file=sys.stderr)
        raise
    finally:
        if bar is not None:
            bar.close()
        events.close()
    if result is None:  # pragma: no cover - a rollout always ends with Finished
        raise RuntimeError("rollout ended without a result")
    return result


def save_motion(path: str | Path, result: RolloutResult, body, *, instruction: str, scene: str, seed: int,
                checkpoint: str | Path | None, config: RolloutConfig | None = None, sample: int = 0) -> Path:
    """Write the motion file (:mod:`ssomotion.body.motion_file`, atomic) of sample
    ``sample``: ``params (T, 69)``, ``joints (T, 22, 3)`` world, ``fps``, ``action (T,)``
    names, ``round_frames`` (S) and ``history`` (H) of the rollout's ``config`` (default:
    :class:`RolloutConfig`'s), and the metadata ``task (T,)``, ``instruction``, ``scene``,
    ``seed``, ``checkpoint``, ``body_model``, ``timeouts``; with several samples also
    ``samples (B, T_max, 69)`` (each padded with its last frame) and their ``lengths (B,)``."""
    from ssomotion.body.motion import Motion
    from ssomotion.body.motion_file import write_motion_file

    cfg = config if config is not None else RolloutConfig()
    params = result.sample(sample)
    n = len(params)
    motion = Motion(params, fps=result.fps, actions=result.sample_actions[sample][:n], source="ssomotion synthesis")
    joints = motion.joints(body).astype(np.float32)
    meta = dict(task=result.sample_tasks[sample, :n].astype(np.int64), instruction=np.array(instruction),
                scene=np.array(scene), seed=np.int64(seed), checkpoint=np.array(str(checkpoint or "")),
                body_model=np.array(body.describe()), timeouts=np.array(result.sample_timeouts[sample], np.int64))
    if result.params.shape[0] > 1:
        meta.update(samples=result.params, lengths=result.lengths.astype(np.int64))
    return write_motion_file(path, motion, joints=joints, round_frames=cfg.round_frames, history=cfg.history, meta=meta)


def check_instruction(text: str) -> str:
    text = (text or "").strip()
    if not text:
        raise SSOMotionError("empty instruction; e.g. \"walk to the sofa, then sit on it\"")
    return text
