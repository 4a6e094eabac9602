"""The viewer's state and commands, without any window: :class:`Session`.

A session holds the loaded scene (mesh and/or SSO), the start pose, the goal and pending
task, the instruction text, a motion being played, the layer switches and the map modes.
Commands change that state and notify observers (``session.subscribe(fn)``; ``fn(change)``
gets one :class:`Change` per thing that changed). The Qt window and the headless renderer
are such observers; the tests drive a session directly.

Errors a user can cause (:class:`~ssomotion.errors.SSOMotionError`: a bad file, a bad
value) never escape a command: the command returns False, ``session.status`` holds the
message at level ``error`` and the previous state is kept.

Slow work is split into a pure *prepare* step that may run on a worker thread
(:func:`prepare_scene`, :func:`prepare_motion`, :meth:`Session.pull_rollout`) and a quick
*apply* step on the owner's thread (:meth:`Session.apply_scene`, ...). The one-call
commands (:meth:`Session.load_scene`, :meth:`Session.load_motion`) do both.

Rollouts (synthesis) plug in through :class:`~viewer.protocol.RolloutBackend`: a callable taking a
:class:`~viewer.protocol.RolloutRequest` and returning an iterator of the library's rollout
events (:mod:`ssomotion.synthesis.events`: :class:`PathPlanned`, :class:`RoundStarted`,
:class:`DenoiseStepEvent`, :class:`RoundDone`, :class:`TaskSwitched`, :class:`Finished`), which the
session applies as they are, following sample 0. :func:`find_rollout_backend` returns the
synthesis backend (:mod:`viewer.backend`) for a checkpoint (default: the shipped one);
without a checkpoint the session can only play motion files.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from types import MappingProxyType
from typing import Any, Callable, Iterator, Mapping

import numpy as np

from ssomotion.conventions import FPS
from ssomotion.errors import SSOMotionError, ValueRangeError
from ssomotion.occupancy.config import DEFAULT_GRID, SensorGridConfig
from ssomotion.occupancy.frame import BodyFrame
from ssomotion.occupancy.sso import SceneOccupancy
from ssomotion.occupancy.triplane import PLANES, TriPlaneMaps, compute_triplanes
from ssomotion.penetration import CHANNELS, PenetrationMeasure, PenetrationProfile, motion_penetration
from ssomotion.render.cutaway import WALL_MODES
from ssomotion.scene.scene import Scene, SceneObject
from ssomotion.semantics.groups import LIE_CLASSES, SEAT_CLASSES
from ssomotion.synthesis.events import DenoiseStepEvent, Finished, PathPlanned, RoundDone, RoundStarted, TaskSwitched
from viewer.body import BodyPoser, load_body_poser
from viewer.geometry import PLAYBACK_FACES, DisplayMesh, display_mesh, heading_toward, playback_preview, wrap_degrees
from viewer.maps import MAP_MODES
from viewer.motion import MotionTrack, load_motion
from viewer.penetration import BodyDepths, build_measure, standing_floor
from viewer.picking import FLOOR, OBJECT, Hit, MeshPicker, OccupancyPicker, Picker, floor_height
from viewer.protocol import RolloutBackend, RolloutEvent, RolloutRequest, StartPose, Task  # noqa: F401 (re-exported)

log = logging.getLogger(__name__)


# =========================================================================== notifications
class Change(str, Enum):
    """What changed; observers get one per change (several per command are possible)."""

    SCENE = "scene"  # a scene was loaded (everything else may have changed with it)
    START = "start"  # start pose
    GOAL = "goal"  # walk goal
    TASK = "task"  # pending task (sit / lie / walk to an object)
    INSTRUCTION = "instruction"
    MOTION = "motion"  # motion loaded / grown / cleared
    FRAME = "frame"  # the body shown (frame index or start pose) -> body, sensor box, maps
    PLAYBACK = "playback"  # playing / paused, fps, loop
    LAYERS = "layers"  # layer switches
    DISPLAY = "display"  # scene colours, wall mode, map modes
    PATH = "path"  # planned path
    ROLLOUT = "rollout"  # rollout progress (round, denoising preview)
    COMPARE = "compare"  # the second motion of an A/B comparison (viewer.compare)
    STATUS = "status"  # status line


Observer = Callable[[Change], None]


@dataclass(frozen=True)
class Status:
    """The status line: ``level`` is ``info`` or ``error``."""

    text: str = ""
    level: str = "info"

    def __str__(self) -> str:
        return self.text

    @property
    def is_error(self) -> bool:
        return self.level == "error"


# =========================================================================== value types
TASK_ACTIONS = ("sit", "lie", "walk")
_SIT_NAMES = frozenset(SEAT_CLASSES)
_LIE_NAMES = frozenset(LIE_CLASSES)


@dataclass(frozen=True)
class TaskOption:
    action: str
    text: str
    enabled: bool


@dataclass(frozen=True)
class ClickResult:
    """What a click did: ``goal`` (walk goal set), ``start`` (start moved), ``object``
    (choose a task from ``options``), ``ignored`` (a wall...), ``miss`` (nothing hit)."""

    kind: str
    hit: Hit | None = None
    options: tuple[TaskOption, ...] = ()
    message: str = ""


# =========================================================================== click vs drag
@dataclass(frozen=True)
class Click:
    x: float
    y: float
    button: str
    shift: bool


class ClickTracker:
    """Tells a click (press and release without moving) from a drag (camera rotation).

    ``press``, ``move`` and ``release`` take widget pixel positions. A press followed by a
    release counts as a click when the pointer never went farther than ``tolerance_px``
    from the press position in between; anything else is a drag and sets no goal.
    """

    def __init__(self, tolerance_px: float = 4.0):
        self.tolerance_px = float(tolerance_px)
        self._press: tuple[float, float, str, bool] | None = None
        self._max_dist = 0.0

    @property
    def pressed(self) -> bool:
        return self._press is not None

    @property
    def dragging(self) -> bool:
        return self._press is not None and self._max_dist > self.tolerance_px

    @property
    def press_position(self) -> tuple[float, float] | None:
        return None if self._press is None else self._press[:2]

    def press(self, x: float, y: float, button: str = "left", shift: bool = False) -> None:
        self._press = (float(x), float(y), button, bool(shift))
        self._max_dist = 0.0

    def move(self, x: float, y: float) -> bool:
        """Track the pointer; returns whether the gesture is (now) a drag."""
        if self._press is not None:
            self._max_dist = max(self._max_dist, math.hypot(x - self._press[0], y - self._press[1]))
        return self.dragging

    def release(self, x: float, y: float) -> Click | None:
        """End the gesture; a :class:`Click` at the release position, or None for a drag
        (or a release without a press)."""
        if self._press is None:
            return None
        self.move(x, y)
        px, py, button, shift = self._press
        is_click = not self.dragging
        self._press, self._max_dist = None, 0.0
        return Click(float(x), float(y), button, shift) if is_click else None

    def cancel(self) -> None:
        self._press, self._max_dist = None, 0.0


NEEDS_CHECKPOINT = "needs a checkpoint (synthesis module)"

#: A planned path is drawn this far above the floor the rollout plans on, metres.
PATH_LIFT = 0.02

#: What :meth:`Session.pull_rollout` returns last when a backend's events end without a
#: ``Finished`` (applying it ends the rollout, keeping the motion so far).
ENDED = "ended"


def find_rollout_backend(checkpoint: str | Path | None) -> tuple[RolloutBackend | None, str]:
    """``(backend, "")`` for ``checkpoint`` (default: the shipped one, when it exists), or
    ``(None, reason)`` while synthesis or the checkpoint is missing."""
    try:
        from ssomotion.synthesis.api import DEFAULT_CHECKPOINT
        from viewer.backend import SynthesisBackend
    except Exception as e:  # a broken synthesis install must not break the viewer
        return None, f"{NEEDS_CHECKPOINT}: synthesis does not import ({type(e).__name__}: {e})"
    path = Path(checkpoint) if checkpoint is not None else DEFAULT_CHECKPOINT
    if not path.is_file():
        return None, f"{NEEDS_CHECKPOINT}: {path} not found"
    return SynthesisBackend(path), ""


@dataclass
class RolloutState:
    """Progress of the running rollout."""

    events: Iterator[RolloutEvent]
    round: int = -1
    frame_offset: int = 0
    step: int = 0
    num_steps: int = 0
    #: the denoising step shown (None between rounds); its x0 is converted when first read
    preview: DenoiseStepEvent | None = None
    round_maps: TriPlaneMaps | None = None
    task_index: int = 0
    finished: bool = False
    #: frames of sample 0's motion taken from the rounds so far (a round adds the ones past it)
    frames: int = 0

    @property
    def preview_x0(self) -> np.ndarray | None:
        """``(S, 69)`` the shown step's predicted clean motion of sample 0, world."""
        ev = self.preview
        if ev is None or 0 not in ev.samples:
            return None
        return np.asarray(ev.x0[ev.samples.index(0)], np.float32).reshape(-1, 69)


# =========================================================================== scene loading
@dataclass(frozen=True, eq=False)
class PreparedScene:
    """A loaded scene, ready for :meth:`Session.apply_scene`.

    Attributes:
        source: the file, or None for the built-in demo room.
        scene: the mesh scene, or None for a scene read from an SSO file.
        occupancy: its SSO (voxelised from the mesh when needed).
        mesh: what the view draws and picks on (None for SSO-only scenes).
        picker: ray picker over ``mesh`` (or the voxels).
        start: a suggested start pose.
        measure: the scene's penetration measure (furniture and floor apart).
        playback_mesh: a coarser copy of a big ``mesh`` drawn while a motion plays (None
            for meshes of at most :data:`~viewer.geometry.PLAYBACK_FACES` faces).
    """

    source: Path | None
    name: str
    scene: Scene | None
    occupancy: SceneOccupancy
    mesh: DisplayMesh | None
    picker: Picker
    start: StartPose
    measure: PenetrationMeasure | None = None
    playback_mesh: DisplayMesh | None = None


class Cancelled(Exception):
    """Raised by a prepare step when its ``cancelled()`` callback says so."""


ProgressFn = Callable[[float, str], None]


def _noop_progress(fraction: float, text: str) -> None:
    pass


def prepare_scene(source: str | Path | None, progress: ProgressFn | None = None,
                  cancelled: Callable[[], bool] | None = None) -> PreparedScene:
    """Load ``source`` (any scene file, an SSO file / folder, or None = the demo room),
    voxelise it, build its display mesh and picker. Safe on a worker thread.

    Raises :class:`SSOMotionError` for a bad file, :class:`Cancelled` when cancelled.
    """
    from ssomotion.occupancy.sources import is_sso_path
    from ssomotion.occupancy.files import load_occupancy
    from ssomotion.occupancy.voxelizer import voxelize
    from ssomotion.scene.loaders import load_scene

    report = progress or _noop_progress

    def check() -> None:
        if cancelled is not None and cancelled():
            raise Cancelled()

    path = None if source is None or str(source) == "" else Path(source)
    scene: Scene | None
    report(0.02, f"loading {path or 'the demo room'}")
    if path is None:
        from ssomotion.scene.rooms import demo_room

        scene = demo_room()
    elif not path.exists():
        from ssomotion.errors import InputFileError

        raise InputFileError(path, "no such scene file")
    elif is_sso_path(path):
        scene = None
    else:
        scene = load_scene(path)
    check()
    if scene is None:
        report(0.3, f"reading SSO {path.name}")
        occ = load_occupancy(path)
    else:
        report(0.3, f"voxelising {scene.name} ({len(scene.faces):,} faces)")
        occ = voxelize(scene)
    check()
    mesh = playback = None
    if scene is not None:
        report(0.7, "building the display mesh")
        mesh = display_mesh(scene)
        check()
        if len(mesh.faces) > PLAYBACK_FACES:
            report(0.75, f"building the {PLAYBACK_FACES // 1000}k-face playback preview")
            playback = playback_preview(mesh, PLAYBACK_FACES)
    check()
    report(0.8, "building the picker")
    picker: Picker = MeshPicker(mesh) if mesh is not None else OccupancyPicker(occ)
    picker.warm()
    check()
    report(0.85, "building the penetration measure")
    measure = build_measure(occ, scene)
    check()
    start = suggested_start(scene, occ, picker, measure)
    name = scene.name if scene is not None else (occ.name or path.stem)
    report(1.0, "done")
    return PreparedScene(path, name, scene, occ, mesh, picker, start, measure, playback)


def start_floor(picker: Picker, occ: SceneOccupancy, measure: PenetrationMeasure | None, x: float, y: float) -> float:
    """Height (metres) of the soles of a body standing at ``(x, y)``: the floor the picker
    finds there, on the measure's floor when that is the same floor
    (:func:`~viewer.penetration.standing_floor`)."""
    picked = floor_height(picker, x, y, float(occ.max_bound[2]), float(occ.min_bound[2]))
    return standing_floor(picked, measure, occ.voxel_size)


def suggested_start(scene: Scene | None, occ: SceneOccupancy, picker: Picker,
                    measure: PenetrationMeasure | None = None) -> StartPose:
    """The demo room's standing spot, else the library's default start
    (:func:`~ssomotion.synthesis.navigation.standing_spot`, as ``ssomotion synthesize``
    picks it), else the centre; standing on the measure's floor (:func:`start_floor`)."""
    if scene is not None and scene.meta.get("generator") == "demo_room":
        from ssomotion.scene.rooms import DEMO_STAND_POSE

        x, y, h = DEMO_STAND_POSE
    else:
        from ssomotion.synthesis.navigation import standing_spot

        spot = standing_spot(occ)  # the CLI's default start
        centre = (occ.min_bound + occ.max_bound) / 2
        x, y = spot if spot is not None else (float(centre[0]), float(centre[1]))
        h = 0.0
    return StartPose(float(x), float(y), float(h), start_floor(picker, occ, measure, x, y))


def prepare_motion(path: str | Path, body: BodyPoser) -> MotionTrack:
    """Read a motion file and compute its joints when the file has none (worker-safe)."""
    motion = load_motion(path)
    if motion.joints is None:
        motion = motion.with_joints(body.joints(motion.params))
    return motion


# =========================================================================== body state
@dataclass(frozen=True, eq=False)
class BodyState:
    """The body the view shows now.

    Attributes:
        params: ``(69,) float32``.
        vertices: ``(V, 3) float32`` world.
        faces: ``(F, 3) int64``.
        joints: ``(22, 3) float32`` world.
        frame: the body frame (pelvis, heading) the maps are computed in.
        depths: how deep each vertex is in the furniture and under the floor
            (:class:`~viewer.penetration.BodyDepths`).
        standin: True when there is no body model (capsule stand-in).
    """

    params: np.ndarray
    vertices: np.ndarray
    faces: np.ndarray
    joints: np.ndarray
    frame: BodyFrame
    depths: BodyDepths
    standin: bool

    @property
    def penetrating(self) -> np.ndarray:
        """``(V,) bool`` vertices deeper than the tolerance in the furniture or the floor."""
        return self.depths.penetrating

    @property
    def depth(self) -> np.ndarray:
        """``(V,) float32`` penetration depth, metres (0 outside)."""
        return self.depths.depth


# =========================================================================== the session
LAYER_DEFAULTS: Mapping[str, bool] = MappingProxyType({
    "scene": True,  # scene mesh
    "voxels": False,  # SSO voxels
    "sensor_box": True,  # the 4 x 4 x 3.2 m sensor grid box
    "sensor_points": False,  # every 10th sensor, occupied ones coloured
    "body": True,
    "skeleton": True,
    "penetration": True,  # body vertices inside the scene in red
    "markers": True,  # start, goal, task target
    "path": True,  # planned path
    "trajectory": True,  # the motion's pelvis track
    "legend": True,  # label legend (semantic colours)
})  # fmt: skip
SCENE_COLORS = ("rgb", "semantic")
#: Pelvis above the soles of a standing body when no body model is loaded yet, metres.
STANDING_PELVIS_HEIGHT = 0.93
#: Sensor stride of the sparse sensor-point layer.
SENSOR_POINT_STRIDE = 10


class Session:
    """All viewer state and commands (see the module docstring).

    Args:
        body: the body poser; None loads :func:`~viewer.body.load_body_poser` on first use.
        checkpoint: synthesis checkpoint for :func:`find_rollout_backend`.
        rollout_backend: a backend to use instead of looking one up (tests, plug-ins).
        grid: sensor grid of the tri-plane maps.
    """

    def __init__(self, body: BodyPoser | None = None, checkpoint: str | Path | None = None,
                 rollout_backend: RolloutBackend | None = None, grid: SensorGridConfig = DEFAULT_GRID):
        self.grid = grid
        self.checkpoint = Path(checkpoint) if checkpoint else None
        self._body = body
        self._observers: list[Observer] = []
        # scene
        self.prepared: PreparedScene | None = None
        self._measure: PenetrationMeasure | None = None
        # interaction state
        self.start = StartPose(0.0, 0.0, 0.0, 0.0)
        self.goal: tuple[float, float, float] | None = None
        self.task: Task | None = None
        self.pending_pick: Hit | None = None
        self.instruction = ""
        self.planned_path: np.ndarray | None = None
        # motion and playback
        self.motion: MotionTrack | None = None
        self.frame_index = 0
        self.showing = "start"  # "start" or "motion"
        self.playing = False
        self.playback_fps = 30.0
        self.loop = True
        self._clock = 0.0
        # display
        self._layers = dict(LAYER_DEFAULTS)
        self.scene_colors = "rgb"
        self.walls = "cutaway"
        self.map_modes: dict[str, str] = {p: "rgb" for p in PLANES}
        self.status = Status("ready")
        # caches
        self._body_cache: tuple[Any, BodyState] | None = None
        self._maps_cache: tuple[Any, TriPlaneMaps] | None = None
        self._profile_cache: tuple[Any, PenetrationProfile] | None = None
        self.maps_computed = 0
        # rollouts
        if rollout_backend is not None:
            self.rollout_backend, self.rollout_unavailable = rollout_backend, ""
        else:
            self.rollout_backend, self.rollout_unavailable = find_rollout_backend(self.checkpoint)
        self.rollout: RolloutState | None = None

    # ------------------------------------------------------------------ observers
    def subscribe(self, fn: Observer) -> Callable[[], None]:
        """Call ``fn(change)`` after every change; returns a function that unsubscribes."""
        self._observers.append(fn)
        return lambda: self._observers.remove(fn) if fn in self._observers else None

    def _emit(self, *changes: Change) -> None:
        for change in changes:
            for fn in list(self._observers):
                try:
                    fn(change)
                except Exception:  # an observer's bug must not break the command
                    log.exception("viewer observer failed on %s", change)

    def notify(self, *changes: Change) -> None:
        """Tell the observers about ``changes`` made outside the session (e.g. :mod:`viewer.compare`)."""
        self._emit(*changes)

    def info(self, text: str) -> None:
        self.status = Status(text, "info")
        log.debug("status: %s", text)
        self._emit(Change.STATUS)

    def error(self, text: str) -> None:
        self.status = Status(text, "error")
        log.debug("status (error): %s", text)
        self._emit(Change.STATUS)

    # ------------------------------------------------------------------ resources
    @property
    def body(self) -> BodyPoser:
        """The body poser (loaded on first use when not given)."""
        if self._body is None:
            self._body = load_body_poser()
        return self._body

    @property
    def body_loaded(self) -> bool:
        return self._body is not None

    def set_body(self, body: BodyPoser) -> None:
        self._body = body
        self._body_cache = None
        self._emit(Change.FRAME)

    # ------------------------------------------------------------------ scene
    @property
    def scene(self) -> Scene | None:
        return self.prepared.scene if self.prepared else None

    @property
    def occupancy(self) -> SceneOccupancy | None:
        return self.prepared.occupancy if self.prepared else None

    @property
    def mesh(self) -> DisplayMesh | None:
        return self.prepared.mesh if self.prepared else None

    @property
    def scene_name(self) -> str:
        return self.prepared.name if self.prepared else ""

    def load_scene(self, source: str | Path | None = None) -> bool:
        """Load a scene file / SSO (None: the demo room) synchronously; on error keep the
        current scene and report in :attr:`status`."""
        try:
            prepared = prepare_scene(source)
        except SSOMotionError as e:
            self.error(f"could not load scene: {e}" + (f" (kept {self.scene_name})" if self.prepared else ""))
            return False
        self.apply_scene(prepared)
        return True

    def apply_scene(self, prepared: PreparedScene) -> None:
        """Make ``prepared`` the current scene; the start moves to its suggested pose and
        goal, task, path and rollout are cleared (they belonged to the old scene)."""
        self.prepared = prepared
        self._measure = prepared.measure
        self.start = prepared.start
        self.goal, self.task, self.pending_pick, self.planned_path = None, None, None, None
        self.rollout = None
        self.showing = "motion" if self.motion is not None else "start"
        self._body_cache = self._maps_cache = None
        what = f"{prepared.mesh.decimated_from:,}-face scene drawn as a {len(prepared.mesh.faces):,}-face preview" \
            if prepared.mesh is not None and prepared.mesh.decimated_from else \
            (f"{len(prepared.scene.faces):,} faces" if prepared.scene is not None else "SSO only, no mesh")
        self.info(self._noted(f"loaded {prepared.name} ({what}; {len(prepared.occupancy):,} voxels)"))
        self._emit(Change.SCENE, Change.START, Change.GOAL, Change.TASK, Change.PATH, Change.ROLLOUT, Change.FRAME)

    def object_of(self, instance: int) -> SceneObject | None:
        if self.scene is None or instance < 0:
            return None
        return next((o for o in self.scene.objects if o.instance == instance), None)

    def target_name(self, hit: Hit) -> str:
        obj = self.object_of(hit.instance)
        if obj is not None:
            return f"{obj.category} #{obj.instance}"
        return hit.label_name + (f" #{hit.instance}" if hit.instance >= 0 else "")

    def floor_z_at(self, x: float, y: float) -> float:
        """Where a body standing at ``(x, y)`` puts its soles (:func:`start_floor`), metres."""
        if self.prepared is None:
            return 0.0
        return start_floor(self.prepared.picker, self.prepared.occupancy, self._measure, x, y)

    # ------------------------------------------------------------------ start, goal, tasks
    def set_start(self, x: float | None = None, y: float | None = None, heading_deg: float | None = None) -> bool:
        """Move / turn the start pose (None keeps a value); shows the start pose."""
        s = self.start
        x = s.x if x is None else x
        y = s.y if y is None else y
        h = s.heading_deg if heading_deg is None else heading_deg
        values = (x, y, h)
        if not all(isinstance(v, (int, float, np.floating, np.integer)) and math.isfinite(v) for v in values):
            self.error(f"start pose: x, y and heading must be finite numbers, got {values}")
            return False
        floor_z = s.floor_z if (x, y) == (s.x, s.y) else self.floor_z_at(float(x), float(y))
        self.start = StartPose(float(x), float(y), wrap_degrees(float(h)), float(floor_z))
        self.showing = "start"
        self.playing = False
        self._emit(Change.START, Change.FRAME)
        return True

    def rotate_start(self, delta_deg: float) -> bool:
        """Turn the start heading by ``delta_deg`` (counter-clockwise positive)."""
        return self.set_start(heading_deg=self.start.heading_deg + float(delta_deg))

    def aim_start(self, point) -> bool:
        """Turn the start to face ``point`` (x, y); no change when it is on the start."""
        h = heading_toward((self.start.x, self.start.y), point)
        return self.set_start(heading_deg=h) if h is not None else False

    def set_goal(self, point) -> bool:
        """Set the walk goal ``(x, y[, z])`` (z defaults to the floor there)."""
        p = [float(v) for v in point]
        if len(p) not in (2, 3) or not all(math.isfinite(v) for v in p):
            self.error(f"goal: expected 2 or 3 finite numbers, got {point!r}")
            return False
        if len(p) == 2:
            p.append(self.floor_z_at(p[0], p[1]))
        self.goal = (p[0], p[1], p[2])
        self.info(f"walk goal at ({p[0]:.2f}, {p[1]:.2f})")
        self._emit(Change.GOAL)
        return True

    def clear_goal(self) -> None:
        self.goal, self.task, self.pending_pick = None, None, None
        self._emit(Change.GOAL, Change.TASK)

    def task_options(self, hit: Hit) -> tuple[TaskOption, ...]:
        """The menu for a click on an object: sit / lie / walk to, each enabled when the
        object supports it (its annotated surfaces, else its label)."""
        obj = self.object_of(hit.instance)
        name = self.target_name(hit)
        kinds = {s.get("kind") for s in obj.surfaces} if obj is not None and obj.surfaces else None
        label = hit.label_name if obj is None else obj.category
        sit = ("seat" in kinds or "lie" in kinds) if kinds is not None else label in _SIT_NAMES or hit.label_name in _SIT_NAMES
        lie = ("lie" in kinds) if kinds is not None else label in _LIE_NAMES or hit.label_name in _LIE_NAMES
        return (TaskOption("sit", f"sit on {name}", bool(sit)), TaskOption("lie", f"lie on {name}", bool(lie)),
                TaskOption("walk", f"walk to {name}", True))

    def choose_task(self, action: str, hit: Hit | None = None) -> bool:
        """Store the pending task ``action`` on ``hit`` (default: the last object clicked)."""
        hit = hit or self.pending_pick
        if hit is None:
            self.error("task: click an object first")
            return False
        if action not in TASK_ACTIONS:
            self.error(f"task: action must be one of {', '.join(TASK_ACTIONS)}, got {action!r}")
            return False
        self.task = Task(action, self.target_name(hit), hit.instance, hit.label, tuple(float(v) for v in hit.point))
        self.pending_pick = None
        self.info(f"pending task: {self.task.describe()}")
        self._emit(Change.TASK)
        return True

    def set_task(self, action: str, instance: int) -> bool:
        """Store the pending task ``action`` on object ``instance`` (as a click on its top)."""
        obj = self.object_of(int(instance))
        if obj is None:
            ids = ", ".join(str(o.instance) for o in self.scene.objects) if self.scene is not None else ""
            self.error(f"task: {self.scene_name or 'the scene'} has no object #{instance}" + (f" (objects: {ids})" if ids else ""))
            return False
        (x0, y0, _), (x1, y1, z1) = obj.bbox
        return self.choose_task(action, Hit(np.array([(x0 + x1) / 2, (y0 + y1) / 2, z1]), 0.0, obj.label, obj.instance))

    def set_instruction(self, text: str) -> None:
        """Store the instruction text (synthesis parses it into tasks)."""
        self.instruction = str(text)
        self._emit(Change.INSTRUCTION)

    def set_path(self, points: np.ndarray | None) -> bool:
        """Set the planned path ``(K, 3)`` (or None)."""
        if points is not None:
            pts = np.asarray(points, np.float64)
            if pts.ndim != 2 or pts.shape[1] != 3 or not np.isfinite(pts).all():
                self.error(f"path: expected (K, 3) finite points, got shape {pts.shape}")
                return False
            points = pts
        self.planned_path = points
        self._emit(Change.PATH)
        return True

    # ------------------------------------------------------------------ picking
    def pick(self, origin, direction, hidden: np.ndarray | None = None) -> Hit | None:
        """First scene surface along the ray (see :mod:`viewer.picking`)."""
        if self.prepared is None:
            return None
        return self.prepared.picker.cast(origin, direction, hidden)

    def click(self, origin, direction, shift: bool = False, hidden: np.ndarray | None = None) -> ClickResult:
        """Act on a click along a world ray: shift sets the start position; the floor sets
        the walk goal; an object asks for a task (``options``); walls are ignored."""
        try:
            hit = self.pick(origin, direction, hidden)
        except SSOMotionError as e:
            self.error(str(e))
            return ClickResult("miss", message=str(e))
        if hit is None:
            self.info("nothing under the cursor")
            return ClickResult("miss", message="nothing under the cursor")
        if shift:
            if hit.kind != FLOOR:
                self.info(f"the start must be on the floor, not on {self.target_name(hit)}")
                return ClickResult("ignored", hit, message=self.status.text)
            self.set_start(float(hit.point[0]), float(hit.point[1]))
            self.info(f"start at ({hit.point[0]:.2f}, {hit.point[1]:.2f}); drag or Shift+←/→ to turn")
            return ClickResult("start", hit, message=self.status.text)
        if hit.kind == FLOOR:
            self.set_goal(hit.point)
            return ClickResult("goal", hit, message=self.status.text)
        if hit.kind == OBJECT:
            self.pending_pick = hit
            options = self.task_options(hit)
            self.info(f"{self.target_name(hit)}: choose " + " / ".join(o.action for o in options if o.enabled))
            return ClickResult("object", hit, options, self.status.text)
        self.info(f"{self.target_name(hit)} is not a walk or task target")
        return ClickResult("ignored", hit, message=self.status.text)

    # ------------------------------------------------------------------ motion and playback
    @property
    def num_frames(self) -> int:
        return len(self.motion) if self.motion is not None else 0

    def load_motion(self, path: str | Path) -> bool:
        """Load a motion ``.npz`` (computing joints when absent); on error keep the current one."""
        try:
            motion = prepare_motion(path, self.body)
        except SSOMotionError as e:
            self.error(f"could not load motion: {e}")
            return False
        self.apply_motion(motion)
        return True

    def apply_motion(self, motion: MotionTrack | None, follow_start: bool = True) -> None:
        """Make ``motion`` current (None clears it); shows its first frame. With
        ``follow_start`` the start pose moves to the motion's first frame (pelvis x, y and
        heading), so the start-pose panel and a new rollout begin where the motion does."""
        if motion is not None and follow_start and self.prepared is not None:
            self.start = self.start_of(motion)
            self._emit(Change.START)
        self.motion = motion
        self.frame_index = 0
        self.playing = False
        self._clock = 0.0
        self.showing = "motion" if motion is not None else "start"
        if motion is not None:
            self.playback_fps = motion.fps
            self.info(self._noted(f"motion {motion.name}: {len(motion)} frames at {motion.fps:g} fps"))
        self._body_cache = None
        self._emit(Change.MOTION, Change.PLAYBACK, Change.FRAME)

    def start_of(self, motion: MotionTrack) -> StartPose:
        """The start pose of ``motion``'s first frame: its pelvis ``(x, y)``, its heading (from
        the hips) and the floor there."""
        joints = motion.joints[0] if motion.joints is not None else self.body.joints(motion.params[:1])[0]
        frame = _frame_of(np.asarray(joints, np.float64), motion.params[0])
        x, y = float(frame.pelvis[0]), float(frame.pelvis[1])
        return StartPose(x, y, wrap_degrees(math.degrees(frame.heading)), self.floor_z_at(x, y))

    def seek(self, index: int) -> bool:
        """Show motion frame ``index`` (clamped to the motion)."""
        if self.motion is None:
            return False
        i = int(min(max(int(index), 0), len(self.motion) - 1))
        if i == self.frame_index and self.showing == "motion":
            return False
        self.frame_index, self.showing = i, "motion"
        self._emit(Change.FRAME)
        return True

    def step(self, n: int = 1) -> bool:
        """Step ``n`` frames (negative: back); wraps when looping."""
        if self.motion is None:
            return False
        self.pause()
        i = self.frame_index + int(n) if self.showing == "motion" else (0 if n >= 0 else len(self.motion) - 1)
        if self.loop:
            i %= len(self.motion)
        return self.seek(i)

    def next_round_frame(self) -> int | None:
        """First frame of the next synthesis round of the loaded motion (wrapping), or None.

        Rounds start every ``round_frames - history`` frames (the motion file's
        ``round_frames`` and ``history``, default 30 and 5: frames 0, 25, 50, ...), at the
        frame the round's body frame and maps are anchored at."""
        if self.motion is None:
            return None
        m = self.motion
        nxt = m.round_start(m.round_of(self.frame_index) + 1) if self.showing == "motion" else 0
        return nxt if nxt < len(m) else (0 if self.loop else len(m) - 1)

    def step_round(self) -> bool:
        """Jump to the start of the next round of the loaded motion."""
        i = self.next_round_frame()
        if i is None:
            return False
        self.pause()
        return self.seek(i)

    def play(self) -> bool:
        if self.motion is None:
            self.info("load a motion (--motion FILE.npz) to play")
            return False
        at_end = self.frame_index >= len(self.motion) - 1 and not self.loop
        if self.showing != "motion" or at_end:
            self.frame_index = 0 if at_end else self.frame_index
            self.showing = "motion"
            self._emit(Change.FRAME)
        self.playing, self._clock = True, 0.0
        self._emit(Change.PLAYBACK)
        return True

    def pause(self) -> None:
        if self.playing:
            self.playing = False
            self._emit(Change.PLAYBACK)

    def toggle_play(self) -> bool:
        if self.playing:
            self.pause()
            return False
        return self.play()

    def set_fps(self, fps: float) -> bool:
        if not (math.isfinite(fps) and 0.5 <= fps <= 240):
            self.error(f"playback fps must be in [0.5, 240], got {fps}")
            return False
        self.playback_fps = float(fps)
        self._emit(Change.PLAYBACK)
        return True

    def set_loop(self, loop: bool) -> None:
        self.loop = bool(loop)
        self._emit(Change.PLAYBACK)

    def advance(self, seconds: float) -> bool:
        """Advance playback by ``seconds`` of wall time; returns whether the frame changed."""
        if not self.playing or self.motion is None:
            return False
        self._clock += max(0.0, float(seconds))
        n = int(self._clock * self.playback_fps)
        if n == 0:
            return False
        self._clock -= n / self.playback_fps
        i, last = self.frame_index + n, len(self.motion) - 1
        if i > last:
            if self.loop:
                i %= len(self.motion)
            else:
                i = last
                self.playing = False
                self._emit(Change.PLAYBACK)
        return self.seek(i)

    def reset(self) -> None:
        """Pause and go back to the first frame (or the start pose without a motion)."""
        self.playing, self._clock = False, 0.0
        self.frame_index = 0
        self.showing = "motion" if self.motion is not None else "start"
        if self.rollout is not None:
            self.rollout.preview = None
        self.info("reset")
        self._emit(Change.PLAYBACK, Change.FRAME, Change.ROLLOUT)

    # ------------------------------------------------------------------ display options
    @property
    def layers(self) -> Mapping[str, bool]:
        return MappingProxyType(self._layers)

    def set_layer(self, name: str, visible: bool) -> bool:
        if name not in self._layers:
            self.error(f"no layer {name!r}; layers: {', '.join(self._layers)}")
            return False
        if self._layers[name] != bool(visible):
            self._layers[name] = bool(visible)
            self._emit(Change.LAYERS)
        return True

    def toggle_layer(self, name: str) -> bool:
        return self.set_layer(name, not self._layers.get(name, False))

    def set_scene_colors(self, mode: str) -> bool:
        if mode not in SCENE_COLORS:
            self.error(f"scene colours must be one of {', '.join(SCENE_COLORS)}, got {mode!r}")
            return False
        self.scene_colors = mode
        self._emit(Change.DISPLAY)
        return True

    def set_walls(self, mode: str) -> bool:
        if mode not in WALL_MODES:
            self.error(f"walls must be one of {', '.join(WALL_MODES)}, got {mode!r}")
            return False
        self.walls = mode
        self._emit(Change.DISPLAY)
        return True

    def set_map_mode(self, plane: str, mode: str) -> bool:
        """Show ``plane`` (or ``all``) as ``rgb``, ``depth`` or ``semantic``."""
        if mode not in MAP_MODES or (plane != "all" and plane not in PLANES):
            self.error(f"map mode: plane must be one of {', '.join(PLANES)} or all and mode one of {', '.join(MAP_MODES)}")
            return False
        for p in PLANES if plane == "all" else (plane,):
            self.map_modes[p] = mode
        self._emit(Change.DISPLAY)
        return True

    # ------------------------------------------------------------------ derived views
    def _body_key(self) -> tuple:
        if self.showing == "motion" and self.motion is not None:
            return ("motion", id(self.motion), self.frame_index, id(self._body))
        return ("start", self.start, id(self._body))

    def current_params(self) -> np.ndarray:
        """``(69,) float32`` body parameters shown now."""
        if self.showing == "motion" and self.motion is not None:
            return self.motion.params[self.frame_index]
        s = self.start
        return self.body.stand_params(s.x, s.y, s.floor_z, s.heading_deg)

    @property
    def body_state(self) -> BodyState:
        """The posed body shown now (cached per frame)."""
        key = self._body_key()
        if self._body_cache is not None and self._body_cache[0] == key:
            return self._body_cache[1]
        params = self.current_params()
        verts, joints = self.body.pose(params[None])
        verts, joints = verts[0], joints[0]
        if self.showing == "motion" and self.motion is not None and self.motion.joints is not None:
            joints = self.motion.joints[self.frame_index]
        frame = _frame_of(joints, params)
        depths = BodyDepths.of(self._measure, verts) if self._measure is not None else BodyDepths.none(len(verts))
        state = BodyState(params, verts, self.body.faces, joints, frame, depths, self.body.is_standin)
        self._body_cache = (key, state)
        return state

    @property
    def current_frame(self) -> BodyFrame:
        """The body frame (pelvis, heading) of the body shown now."""
        if self.showing == "start" or self.motion is None:
            s = self.start
            height = getattr(self._body, "pelvis_height", STANDING_PELVIS_HEIGHT)
            return BodyFrame.from_heading_deg((s.x, s.y, s.floor_z + height), s.heading_deg)
        return self.body_state.frame

    @property
    def maps(self) -> TriPlaneMaps | None:
        """Tri-plane maps around the current body frame (computed once per frame)."""
        if self.prepared is None:
            return None
        frame = self.current_frame
        key = (id(self.prepared), tuple(np.round(frame.pelvis, 6)), round(frame.heading, 9))
        if self._maps_cache is not None and self._maps_cache[0] == key:
            return self._maps_cache[1]
        maps = compute_triplanes(self.prepared.occupancy, frame, self.grid)
        self.maps_computed += 1
        self._maps_cache = (key, maps)
        return maps

    def trajectory(self) -> np.ndarray | None:
        """``(T, 3)`` pelvis track of the loaded motion, or None."""
        if self.motion is None or self.motion.joints is None:
            return None
        return self.motion.joints[:, 0].astype(np.float64)

    @property
    def penetration_kind(self) -> str:
        """How the measure finds depth into furniture (``"mesh distance"``, ``"SSO voxels"``), or ``"none"``."""
        return self._measure.kind if self._measure is not None else "none"

    @property
    def penetration_note(self) -> str:
        """The measure's remark (``"no floor found; floor penetration off"``), or ""."""
        return self._measure.note if self._measure is not None else ""

    def _noted(self, text: str) -> str:
        """``text`` with the measure's note appended (``"...; no floor found; floor penetration off"``)."""
        return f"{text}; {self.penetration_note}" if self.penetration_note else text

    def _profile_key(self, motion: MotionTrack | None = None) -> tuple | None:
        """What a penetration profile depends on (the objects themselves: compared by ``is``)."""
        motion = motion if motion is not None else self.motion
        if motion is None or self._measure is None:
            return None
        return (motion, self._measure, self.body)

    def _profile_cached(self, key: tuple) -> PenetrationProfile | None:
        c = self._profile_cache
        if c is not None and len(c[0]) == len(key) and all(a is b for a, b in zip(c[0], key)):
            return c[1]
        return None

    def compute_penetration_profile(self, motion: MotionTrack | None = None,
                                    cancelled: Callable[[], bool] | None = None) -> PenetrationProfile | None:
        """Penetration of every frame of ``motion`` (default: the loaded one) in the current
        scene, the furniture and the floor apart, without storing it (worker-safe; raises
        :class:`Cancelled`)."""
        motion = motion if motion is not None else self.motion
        if motion is None or self._measure is None:
            return None
        profile = motion_penetration(motion.params, self.body, self._measure, cancelled=cancelled)
        if profile is None:
            raise Cancelled()
        return profile

    def set_penetration_profile(self, motion: MotionTrack, profile: PenetrationProfile | None) -> None:
        """Store a profile computed for ``motion`` (e.g. on a worker thread)."""
        key = self._profile_key(motion)
        if profile is not None and key is not None and len(profile) == len(motion):
            self._profile_cache = (key, profile)

    @property
    def penetration(self) -> PenetrationProfile | None:
        """Penetration of every frame of the loaded motion in this scene
        (:class:`ssomotion.penetration.PenetrationProfile`: ``objects`` and ``floor``
        channels; computed on first use and cached; None without a motion)."""
        key = self._profile_key()
        if key is None:
            return None
        profile = self._profile_cached(key)
        if profile is None:
            profile = self.compute_penetration_profile()
            self._profile_cache = (key, profile)
        return profile

    def seek_worst_penetration(self, channel: str | None = None) -> bool:
        """Show the frame of the loaded motion that penetrates the scene deepest: in
        ``channel`` (``"objects"``: furniture and walls, ``"floor"``) or in either (None)."""
        if channel is not None and channel not in CHANNELS:
            self.error(f"penetration channel must be one of {', '.join(CHANNELS)}, got {channel!r}")
            return False
        p = self.penetration
        if p is None:
            self.info("load a motion first")
            return False
        if channel == "floor" and p.note:
            self.info(p.note)
            return False
        chan = p if channel is None else p.channel(channel)
        if chan.worst < 0:
            self.info("no " + ("" if channel is None else f"{chan.title} ") + "penetration in the motion")
            return False
        self.pause()
        self.seek(chan.worst)
        # "worst penetration: furniture: frame 6, ...; floor: frame 6 clean" / "worst floor: frame 12, ..."
        self.info(f"worst penetration: {p.describe(p.worst)}" if channel is None else f"worst {chan.describe()}")
        return True

    # ------------------------------------------------------------------ rollouts
    @property
    def can_synthesize(self) -> bool:
        return self.rollout_backend is not None and self.prepared is not None

    def rollout_request(self, seed: int = 0) -> RolloutRequest:
        p = self.prepared
        assert p is not None
        return RolloutRequest(p.scene, p.occupancy, p.source, self.start, self.goal, self.task, self.instruction,
                              self.checkpoint, seed)

    def start_rollout(self, seed: int = 0) -> bool:
        """Begin a rollout with the current start, goal, task and instruction."""
        if self.rollout_backend is None:
            self.error(self.rollout_unavailable or NEEDS_CHECKPOINT)
            return False
        if self.prepared is None:
            self.error("load a scene first")
            return False
        try:
            events = iter(self.rollout_backend(self.rollout_request(seed)))
        except SSOMotionError as e:
            self.error(f"synthesis: {e}")
            return False
        self.rollout = RolloutState(events)
        self.apply_motion(None)
        self.info("synthesis started")
        self._emit(Change.ROLLOUT)
        return True

    def pull_rollout(self, until: str = "step", cancelled: Callable[[], bool] | None = None,
                     on_event: Callable[[RolloutEvent], None] | None = None) -> list[RolloutEvent]:
        """Run the rollout up to the next ``step`` (denoising step), ``round`` (round done)
        or ``all`` (finished) and return the events on the way, without applying them
        (worker-safe: it only advances the backend's iterator). ``on_event(ev)`` sees each
        event as it comes (progress); when ``cancelled()`` turns true the events so far are
        returned (the iterator stays where it is, so applying them keeps the state whole).
        Events ending without a ``Finished`` end with :data:`ENDED`."""
        if self.rollout is None or self.rollout.finished:
            return []
        stop = {"step": (DenoiseStepEvent, RoundDone, Finished), "round": (RoundDone, Finished), "all": (Finished,)}[until]
        out: list[RolloutEvent] = []
        for ev in self.rollout.events:
            out.append(ev)
            if on_event is not None:
                on_event(ev)
            if isinstance(ev, stop) or (cancelled is not None and cancelled()):
                break
        else:
            out.append(ENDED)
        if out and isinstance(out[-1], DenoiseStepEvent):
            out[-1].x0  # the step to show: its world x0 converted here (the worker), not when drawn
        return out

    def apply_rollout_event(self, ev: RolloutEvent) -> None:
        """Update the session from one rollout event."""
        r = self.rollout
        if r is None:
            return
        if isinstance(ev, RoundStarted):
            r.round, r.frame_offset, r.round_maps, r.task_index = ev.round, ev.frame_offset, ev.maps, ev.task_index
            r.step, r.preview = 0, None
            self.info(f"round {ev.round} started at frame {ev.frame_offset}")
        elif isinstance(ev, DenoiseStepEvent):
            r.step, r.num_steps, r.preview = ev.step, ev.num_steps, ev
            self.info(f"round {ev.round}: denoising step {ev.step + 1}/{ev.num_steps}")
        elif isinstance(ev, RoundDone):
            so_far = np.asarray(ev.params[0], np.float32).reshape(-1, 69)  # sample 0's motion so far
            params, r.frames = so_far[r.frames:], len(so_far)
            joints = np.asarray(self.body.joints(params), np.float32)
            if self.motion is None:
                motion = MotionTrack(params, joints, float(FPS), round_frames=ev.round_frames, history=ev.history)
            else:
                motion = self.motion.appended(params, joints)
            self.motion, self.showing, self.playing = motion, "motion", False
            self.frame_index = len(motion) - 1
            r.preview = None
            self.info(f"round {ev.round} done: {len(motion)} frames")
            self._emit(Change.MOTION, Change.FRAME)
        elif isinstance(ev, TaskSwitched):
            if ev.sample == 0 and ev.next_index is not None:
                r.task_index = ev.next_index
                self.info(f"task {ev.next_index}: {ev.next_action} {ev.next_target}".rstrip())
        elif isinstance(ev, PathPlanned):
            if ev.sample == 0:
                self.set_path(np.asarray(ev.points, np.float64) + (0.0, 0.0, PATH_LIFT))
        elif isinstance(ev, Finished) or ev is ENDED:
            r.finished, r.preview = True, None
            if isinstance(ev, Finished):
                params = np.asarray(ev.result.sample(0), np.float32)
                keep = self.frame_index
                rounds = {"round_frames": self.motion.round_frames, "history": self.motion.history} if self.motion else {}
                self.apply_motion(MotionTrack(params, np.asarray(self.body.joints(params), np.float32), float(ev.result.fps),
                                              **rounds), follow_start=False)
                self.seek(keep)
            self.info("synthesis finished")
        self._emit(Change.ROLLOUT)

    def step_rollout(self, until: str = "step") -> list[RolloutEvent]:
        """Pull and apply (one-thread convenience)."""
        events = self.pull_rollout(until)
        for ev in events:
            self.apply_rollout_event(ev)
        return events

    def cancel_rollout(self) -> None:
        if self.rollout is not None:
            close = getattr(self.rollout.events, "close", None)
            if close is not None:
                close()
            self.rollout = None
            self.info("synthesis cancelled")
            self._emit(Change.ROLLOUT)


def _frame_of(joints: np.ndarray, params: np.ndarray) -> BodyFrame:
    """Body frame from the hips; from the orient's heading when the hip axis is vertical."""
    try:
        return BodyFrame.from_joints(joints)
    except ValueRangeError:
        from viewer.body import heading_of_orient

        return BodyFrame(np.asarray(joints[0], np.float64), float(heading_of_orient(params[:3])))
