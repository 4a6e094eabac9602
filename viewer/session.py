"""The viewer's state and commands, without any window: :class:`Session`.

A session holds the loaded scene (mesh and/or SSO), the start pose, the goal and pending
task, the instruction text, a motion being played, the layer switches and the map modes.
Commands change that state and notify observers (``session.subscribe(fn)``; ``fn(change)``
gets one :class:`Change` per thing that changed). The Qt window and the headless renderer
are such observers; the tests drive a session directly.

The session is made of parts, each in its own module, which it holds as attributes and
whose commands and state it forwards (``session.seek(i)`` is ``session.playback.seek(i)``):

* ``session.playback`` - :class:`~viewer.playback.Playback`: the frame shown (or the start
  pose), playing / paused, fps, looping, stepping by frames and rounds.
* ``session.display`` - :class:`~viewer.layers.DisplayOptions`: layer switches, scene
  colours, wall mode, map modes.
* ``session.analysis`` - :class:`~viewer.analysis.PenetrationAnalysis`: the scene's
  penetration measure and the penetration profile of the motion, its worst frame.
* ``session.rollout_driver`` - :class:`~viewer.rollout_driver.RolloutDriver`: starting a
  rollout and applying its events.

This module keeps the scene (loading and applying it), the start pose, goal, task, path and
clicks (:mod:`viewer.clicks` holds the click value types), the motion and the posed body
and maps shown now. :class:`Change`, :class:`Status` and :class:`Cancelled` live in
:mod:`viewer.changes` (shared by the parts) and are importable from here.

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
session applies as they are, following sample 0 (:mod:`viewer.rollout_driver`).
:func:`find_rollout_backend` returns the synthesis backend (:mod:`viewer.backend`) for a
checkpoint (default: the shipped one); without a checkpoint the session can only play motion
files.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ssomotion.conventions import ORIENT
from ssomotion.errors import SSOMotionError, ValueRangeError
from ssomotion.occupancy.config import DEFAULT_GRID, SensorGridConfig
from ssomotion.occupancy.frame import BodyFrame
from ssomotion.occupancy.sso import SceneOccupancy
from ssomotion.occupancy.triplane import TriPlaneMaps, compute_triplanes
from ssomotion.penetration import PenetrationMeasure
from ssomotion.scene.scene import Scene, SceneObject
from ssomotion.semantics.groups import LIE_CLASSES, SEAT_CLASSES
from viewer.analysis import PenetrationAnalysis
from viewer.body import BodyPoser, load_body_poser
from viewer.changes import Cancelled, Change, Observer, Status
from viewer.clicks import TASK_ACTIONS, Click, ClickResult, ClickTracker, TaskOption
from viewer.geometry import PLAYBACK_FACES, DisplayMesh, display_mesh, ui_heading_toward, playback_preview, wrap_degrees
from viewer.layers import LAYER_DEFAULTS, SCENE_COLORS, DisplayOptions
from viewer.motion import MotionTrack, load_motion
from viewer.penetration import BodyDepths, build_measure, standing_floor
from viewer.picking import FLOOR, OBJECT, Hit, MeshPicker, OccupancyPicker, Picker, floor_height
from viewer.playback import Playback
from viewer.protocol import RolloutBackend, RolloutEvent, RolloutRequest, StartPose, Task
from viewer.rollout_driver import ENDED, NEEDS_CHECKPOINT, PATH_LIFT, RolloutDriver, RolloutState, find_rollout_backend

__all__ = [
    # this module's own
    "BodyState", "PreparedScene", "ProgressFn", "SENSOR_POINT_STRIDE", "STANDING_PELVIS_HEIGHT", "Session",
    "prepare_motion", "prepare_scene", "start_floor", "suggested_start",
    # the parts' names, importable from here as before the split
    "Cancelled", "Change", "Click", "ClickResult", "ClickTracker", "ENDED", "LAYER_DEFAULTS", "MotionTrack",
    "NEEDS_CHECKPOINT", "Observer", "PATH_LIFT", "RolloutBackend", "RolloutEvent", "RolloutRequest", "RolloutState", "SCENE_COLORS",
    "StartPose", "Status", "TASK_ACTIONS", "Task", "TaskOption", "find_rollout_backend",
]

log = logging.getLogger(__name__)

_SIT_NAMES = frozenset(SEAT_CLASSES)
_LIE_NAMES = frozenset(LIE_CLASSES)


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
    """The library's default start (:func:`~ssomotion.synthesis.navigation.default_start`:
    the demo room's stand pose, else the free floor nearest the centre; where ``ssomotion
    synthesize`` starts), else the centre; standing on the measure's floor (:func:`start_floor`)."""
    from ssomotion.synthesis.navigation import default_start

    start = default_start(occ, scene.name if scene is not None else occ.name)
    if start is None:
        centre = (occ.min_bound + occ.max_bound) / 2
        start = (float(centre[0]), float(centre[1]), 0.0)
    x, y, h = start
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


def _forward(part: str, cls: type, name: str) -> property:
    """``session.<name>``, read-only: attribute ``name`` of the part ``session.<part>`` (an
    instance of ``cls``; a method comes back bound to the part), with its docstring."""
    attr = cls.__dict__.get(name)
    doc = getattr(attr, "__doc__", None) if callable(attr) or isinstance(attr, property) else None
    return property(lambda self: getattr(getattr(self, part), name), doc=doc or f"``session.{part}.{name}``")


# =========================================================================== the session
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
        # interaction state
        self.start = StartPose(0.0, 0.0, 0.0, 0.0)
        self.goal: tuple[float, float, float] | None = None
        self.task: Task | None = None
        self.pending_pick: Hit | None = None
        self.instruction = ""
        self.planned_path: np.ndarray | None = None
        # motion (its playback, the display options and the penetration analysis are parts)
        self.motion: MotionTrack | None = None
        self.playback = Playback(self)
        self.display = DisplayOptions(self)
        self.analysis = PenetrationAnalysis(self)
        self.status = Status("ready")
        # caches
        self._body_cache: tuple[Any, BodyState] | None = None
        self._maps_cache: tuple[Any, TriPlaneMaps] | None = None
        self.maps_computed = 0
        # rollouts
        self.rollout_driver = RolloutDriver(self, rollout_backend)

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
        self.analysis.measure = prepared.measure
        self.start = prepared.start
        self.goal, self.task, self.pending_pick, self.planned_path = None, None, None, None
        self.rollout_driver.rollout = None
        self.playback.showing = "motion" if self.motion is not None else "start"
        self._body_cache = self._maps_cache = None
        what = f"{prepared.mesh.decimated_from:,}-face scene drawn as a {len(prepared.mesh.faces):,}-face preview" \
            if prepared.mesh is not None and prepared.mesh.decimated_from else \
            (f"{len(prepared.scene.faces):,} faces" if prepared.scene is not None else "SSO only, no mesh")
        self.info(self.analysis.noted(f"loaded {prepared.name} ({what}; {len(prepared.occupancy):,} voxels)"))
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
        return start_floor(self.prepared.picker, self.prepared.occupancy, self.analysis.measure, x, y)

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
        self.playback.showing = "start"
        self.playback.playing = False
        self._emit(Change.START, Change.FRAME)
        return True

    def rotate_start(self, delta_deg: float) -> bool:
        """Turn the start heading by ``delta_deg`` (counter-clockwise positive)."""
        return self.set_start(heading_deg=self.start.heading_deg + float(delta_deg))

    def aim_start(self, point) -> bool:
        """Turn the start to face ``point`` (x, y); no change when it is on the start."""
        h = ui_heading_toward((self.start.x, self.start.y), point)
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

    # ------------------------------------------------------------------ motion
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
        self.playback.rewind(motion)
        if motion is not None:
            self.info(self.analysis.noted(f"motion {motion.name}: {len(motion)} frames at {motion.fps:g} fps"))
        self._body_cache = None
        self._emit(Change.MOTION, Change.PLAYBACK, Change.FRAME)

    def start_of(self, motion: MotionTrack) -> StartPose:
        """The start pose of ``motion``'s first frame: its pelvis ``(x, y)``, its heading (from
        the hips) and the floor there."""
        joints = motion.joints[0] if motion.joints is not None else self.body.joints(motion.params[:1])[0]
        frame = _frame_of(np.asarray(joints, np.float64), motion.params[0])
        x, y = float(frame.pelvis[0]), float(frame.pelvis[1])
        return StartPose(x, y, wrap_degrees(math.degrees(frame.heading)), self.floor_z_at(x, y))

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
        measure = self.analysis.measure
        depths = BodyDepths.of(measure, verts) if measure is not None else BodyDepths.none(len(verts))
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

    # ------------------------------------------------------------------ the parts' commands and state
    # (read-only here: state is set on the part, e.g. ``session.playback.showing = "start"``)
    # playback (viewer.playback)
    frame_index = _forward("playback", Playback, "frame_index")
    showing = _forward("playback", Playback, "showing")  # "start" or "motion"
    playing = _forward("playback", Playback, "playing")
    playback_fps = _forward("playback", Playback, "playback_fps")
    loop = _forward("playback", Playback, "loop")
    num_frames = _forward("playback", Playback, "num_frames")
    seek = _forward("playback", Playback, "seek")
    step = _forward("playback", Playback, "step")
    next_round_frame = _forward("playback", Playback, "next_round_frame")
    step_round = _forward("playback", Playback, "step_round")
    play = _forward("playback", Playback, "play")
    pause = _forward("playback", Playback, "pause")
    toggle_play = _forward("playback", Playback, "toggle_play")
    set_fps = _forward("playback", Playback, "set_fps")
    set_loop = _forward("playback", Playback, "set_loop")
    advance = _forward("playback", Playback, "advance")
    reset = _forward("playback", Playback, "reset")
    # display options (viewer.layers)
    layers = _forward("display", DisplayOptions, "layers")
    scene_colors = _forward("display", DisplayOptions, "scene_colors")
    walls = _forward("display", DisplayOptions, "walls")
    map_modes = _forward("display", DisplayOptions, "map_modes")
    set_layer = _forward("display", DisplayOptions, "set_layer")
    toggle_layer = _forward("display", DisplayOptions, "toggle_layer")
    set_scene_colors = _forward("display", DisplayOptions, "set_scene_colors")
    set_walls = _forward("display", DisplayOptions, "set_walls")
    set_map_mode = _forward("display", DisplayOptions, "set_map_mode")
    # penetration analysis (viewer.analysis)
    penetration_kind = _forward("analysis", PenetrationAnalysis, "penetration_kind")
    penetration_note = _forward("analysis", PenetrationAnalysis, "penetration_note")
    penetration = _forward("analysis", PenetrationAnalysis, "penetration")
    compute_penetration_profile = _forward("analysis", PenetrationAnalysis, "compute_penetration_profile")
    set_penetration_profile = _forward("analysis", PenetrationAnalysis, "set_penetration_profile")
    seek_worst_penetration = _forward("analysis", PenetrationAnalysis, "seek_worst_penetration")
    # rollouts (viewer.rollout_driver)
    rollout_backend = _forward("rollout_driver", RolloutDriver, "rollout_backend")
    rollout_unavailable = _forward("rollout_driver", RolloutDriver, "rollout_unavailable")
    rollout = _forward("rollout_driver", RolloutDriver, "rollout")
    can_synthesize = _forward("rollout_driver", RolloutDriver, "can_synthesize")
    rollout_request = _forward("rollout_driver", RolloutDriver, "rollout_request")
    start_rollout = _forward("rollout_driver", RolloutDriver, "start_rollout")
    pull_rollout = _forward("rollout_driver", RolloutDriver, "pull_rollout")
    apply_rollout_event = _forward("rollout_driver", RolloutDriver, "apply_rollout_event")
    step_rollout = _forward("rollout_driver", RolloutDriver, "step_rollout")
    cancel_rollout = _forward("rollout_driver", RolloutDriver, "cancel_rollout")


def _frame_of(joints: np.ndarray, params: np.ndarray) -> BodyFrame:
    """Body frame from the hips; from the orient's heading when the hip axis is vertical."""
    try:
        return BodyFrame.from_joints(joints)
    except ValueRangeError:
        from ssomotion.body.heading import heading_of_orient

        return BodyFrame(np.asarray(joints[0], np.float64), float(heading_of_orient(params[ORIENT])))
