"""From sub-tasks to a plan the rollout only has to roll out.

:func:`plan_tasks` walks through the tasks with the body's state (where it is, which way it
faces, whether it stands, sits or lies and on what) and emits one :class:`PlannedTask` per
motion segment, inserting what the official agent's schedule inserts:

* a ``stand_up`` before walking (or sitting elsewhere) when the body sits or lies;
* a ``walk`` to the standing approach pose before a ``sit`` / ``lie`` when the body is
  farther than ``approach_tolerance`` from it (a ``walk to X`` followed by ``sit on X``
  already ends at X's approach pose);
* ``sit`` <-> ``lie`` on the same object go straight from one to the other.

A walk to an object ends at the reachable floor point nearest its footprint (ties: nearest
the body); a walk to a point at that point (snapped onto reachable floor when inside
furniture). Durations follow the speeds of :class:`~ssomotion.synthesis.config.TimingConfig`.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ssomotion.errors import SSOMotionError
from ssomotion.occupancy.frame import BodyFrame
from ssomotion.occupancy.sso import SceneOccupancy
from ssomotion.scene.scene import Scene, SceneObject
from ssomotion.synthesis.config import DEFAULT_TARGET, DEFAULT_TIMING, TargetConfig, TimingConfig
from ssomotion.synthesis.instructions import ObjectRef, Task, parse_instructions
from ssomotion.synthesis.navigation import Navigator, Path
from ssomotion.synthesis.objects import ObjectCatalog
from ssomotion.synthesis.targets import SDFQuery, TargetPose, standing_params, target_pose

log = logging.getLogger(__name__)


@dataclass(frozen=True, eq=False)
class PlannedTask:
    """One motion segment of the plan.

    Attributes:
        action: ``walk``, ``sit``, ``stand_up`` or ``lie`` (the model's action label).
        task: the instruction sub-task it serves (an inserted segment points at the task
            that needed it).
        inserted: True for a walk / stand-up the planner added.
        start_xy, start_heading_deg: body (pelvis) position and heading at the start.
        goal_xy: ``(2,)`` pelvis position at the end, metres.
        goal_heading_deg: heading at the end (None: wherever the walk ends up facing).
        path: the timed waypoints of a walk (None otherwise).
        target: the sit / lie target pose (for sit / lie; for a walk to an approach pose,
            the pose it approaches).
        goal_params: ``(69,)`` body parameters at the end when known: the target pose of a
            sit / lie, the standing pose of a stand-up or of a walk ending at an approach
            pose; None for other walks. ``goal_params[66:]`` is the SMPL-X translation, not
            the pelvis (see ``goal_pelvis``).
        goal_pelvis: ``(3,)`` world pelvis of ``goal_params`` (None with them).
        duration: seconds of motion (without the hold).
        hold_frames: frames the final pose is held (sit / lie).
        object_instance: the object involved, if any.
        fps: frame rate of :attr:`frames`.
    """

    action: str
    task: Task
    inserted: bool
    start_xy: np.ndarray
    start_heading_deg: float
    goal_xy: np.ndarray
    goal_heading_deg: float | None
    path: Path | None = None
    target: TargetPose | None = None
    goal_params: np.ndarray | None = None
    goal_pelvis: np.ndarray | None = None
    duration: float = 0.0
    hold_frames: int = 0
    object_instance: int | None = None
    fps: float = DEFAULT_TIMING.fps

    @property
    def frames(self) -> int:
        """Frames of motion plus hold."""
        return int(math.ceil(self.duration * self.fps - 1e-9)) + self.hold_frames


@dataclass
class _State:
    xy: np.ndarray
    heading_deg: float
    posture: str = "stand"  # stand | sit | lie
    seat: TargetPose | None = None
    pelvis_z: float = 0.0


@dataclass(frozen=True)
class PlanConfig:
    """Planner numbers (*ours*).

    Attributes:
        approach_tolerance: a body closer than this to the approach pose sits / lies down
            without walking first, metres.
        object_tie: reachable cells within this much of the nearest one to an object's
            footprint count as equally near (the one nearest the body wins), metres.
    """

    approach_tolerance: float = 0.3
    object_tie: float = 0.05
    timing: TimingConfig = field(default_factory=TimingConfig)
    target: TargetConfig = DEFAULT_TARGET


class Planner:
    """Plans tasks in one scene (navigation maps, SDF and target poses are built once).

    Args:
        scene: the scene (objects, annotated surfaces) or None for an SSO alone.
        occ: its occupancy.
        body_model: a :class:`~ssomotion.body.BodyModel` (default: the shared default model,
            loaded when a sit / lie / stand-up needs it).
        sdf: differentiable scene SDF (default: :class:`ssomotion.model.sdf.SceneSDF` of ``occ``).
        rng: draws speeds, holds and approach distances (default: the middles of their ranges).
    """

    def __init__(self, scene: Scene | None, occ: SceneOccupancy, body_model=None, *, sdf: SDFQuery | None = None,
                 navigator: Navigator | None = None, catalog: ObjectCatalog | None = None,
                 config: PlanConfig = PlanConfig(), rng: np.random.Generator | None = None):
        self.scene, self.occ, self.config, self.rng = scene, occ, config, rng
        self.navigator = navigator if navigator is not None else Navigator(occ)
        self.catalog = catalog if catalog is not None else ObjectCatalog.build(scene, occ)
        self._body_model = body_model
        self._sdf = sdf
        self._targets: dict[tuple[int, str], TargetPose] = {}

    # ------------------------------------------------------------------ lazies
    @property
    def body_model(self):
        if self._body_model is None:
            from ssomotion.body import default_body_model

            self._body_model = default_body_model()
        return self._body_model

    @property
    def sdf(self) -> SDFQuery:
        if self._sdf is None:
            from ssomotion.model.sdf import SceneSDF

            self._sdf = SceneSDF.from_occupancy(self.occ).query
        return self._sdf

    def target(self, instance: int, action: str, near_xy, part_xy=None) -> TargetPose:
        """The target pose of ``action`` on object ``instance``, approached from ``near_xy``,
        on the part of it nearest ``part_xy`` when given (:func:`target_pose`); one per
        object, action and part, so a walk and the sit after it agree."""
        key = (instance, action, None if part_xy is None else tuple(float(v) for v in part_xy))
        if key not in self._targets:
            self._targets[key] = target_pose(self.scene, self.occ, self.catalog.get(instance), action, self.body_model,
                                             navigator=self.navigator, sdf=self.sdf, near_xy=near_xy, part_xy=part_xy,
                                             catalog=self.catalog, config=self.config.target, rng=self.rng)
        return self._targets[key]

    def standing(self, xy, heading_deg: float) -> np.ndarray:
        return standing_params(self.body_model, xy, heading_deg, self.navigator.floor_z)

    # ------------------------------------------------------------------ goals
    def object_goal(self, obj: SceneObject, origin_xy: np.ndarray) -> np.ndarray:
        """Reachable floor point nearest ``obj``'s footprint, ties to the one nearest
        ``origin_xy`` (on the loosest map where ``origin_xy`` has any reachable floor)."""
        error = None
        for name in self.navigator.config.radii:
            walk = self.navigator.map(name)
            start, d = walk.nearest(origin_xy)
            if d > walk.config.start_snap:
                error = SSOMotionError(f"start ({origin_xy[0]:.2f}, {origin_xy[1]:.2f}) is {d:.2f} m from walkable floor")
                continue
            cells = np.argwhere(walk.region(start))
            xy = walk.center_of(cells)
            bbox = np.asarray(obj.bbox, float)
            gap = np.linalg.norm(np.maximum(0.0, np.maximum(bbox[0, :2] - xy, xy - bbox[1, :2])), axis=1)
            near = gap <= gap.min() + self.config.object_tie
            if gap.min() > walk.config.goal_snap:
                error = SSOMotionError(f"{obj.category} #{obj.instance} is unreachable: the nearest reachable floor is {gap.min():.2f} m away")
                continue
            cand = xy[near]
            return cand[np.linalg.norm(cand - origin_xy, axis=1).argmin()]
        assert error is not None
        raise error

    # ------------------------------------------------------------------ planning
    def plan(self, tasks: Sequence[Task], start: BodyFrame | Sequence[float], posture: str = "stand") -> list[PlannedTask]:
        """The plan of ``tasks`` from ``start`` (a :class:`BodyFrame`, or ``(x, y,
        heading_deg)`` like :data:`~ssomotion.scene.rooms.DEMO_STAND_POSE`)."""
        state = self._start_state(start, posture)
        out: list[PlannedTask] = []
        for i, task in enumerate(tasks):
            nxt = tasks[i + 1] if i + 1 < len(tasks) else None
            if task.action == "walk":
                self._walk(task, nxt, state, out)
            elif task.action in ("sit", "lie"):
                self._interact(task, state, out)
            elif task.action == "stand_up":
                if state.posture == "stand":
                    log.info("%r: already standing; nothing to do", task.text)
                else:
                    self._stand_up(task, state, out, inserted=False)
            else:  # Task validates its action
                raise SSOMotionError(f"unknown action {task.action!r}")
        return out

    def _start_state(self, start, posture: str) -> _State:
        if isinstance(start, BodyFrame):
            xy, heading = start.pelvis[:2].copy(), start.heading_deg
            z = float(start.pelvis[2])
        else:
            v = [float(x) for x in start]
            if len(v) != 3:
                raise SSOMotionError(f"start must be a BodyFrame or (x, y, heading_deg), got {start!r}")
            xy, heading, z = np.array(v[:2]), v[2], math.nan
        if posture != "stand":
            raise SSOMotionError(f"plans start standing for now, got posture {posture!r}")
        return _State(xy, heading, "stand", None, z)

    def _walk(self, task: Task, nxt: Task | None, state: _State, out: list[PlannedTask], inserted: bool = False,
              approach: TargetPose | None = None) -> None:
        if state.posture != "stand":
            self._stand_up(task, state, out, inserted=True)
        target = approach
        instance = None
        if isinstance(task.target, ObjectRef):
            instance = task.target.instance
            if target is None and nxt is not None and nxt.action in ("sit", "lie") and nxt.target == task.target:
                target = self.target(instance, nxt.action, state.xy, task.target.part)
            goal = target.approach_xy if target is not None else self.object_goal(self.catalog.get(instance), state.xy)
        elif task.target is not None:
            goal = np.asarray(task.target, float)
        else:
            raise SSOMotionError(f"{task.text!r}: walk where?")
        speed = self.config.timing.speed("walk", self.rng)
        path = self.navigator.plan(state.xy, goal, speed)
        if target is not None:  # the approach spot itself: a seat is sat on from where one stands
            path = self.navigator.extend_to(path, goal)
        heading = target.approach_heading_deg if target is not None else path.final_heading_deg
        goal_params = self.standing(path.goal, heading) if target is not None else None
        out.append(PlannedTask("walk", task, inserted, state.xy.copy(), state.heading_deg, path.goal.copy(), heading,
                               path=path, target=target, goal_params=goal_params, goal_pelvis=self.pelvis_of(goal_params),
                               duration=path.duration, object_instance=instance, fps=self.config.timing.fps))
        state.xy = path.goal.copy()
        state.heading_deg = heading if heading is not None else state.heading_deg

    def _interact(self, task: Task, state: _State, out: list[PlannedTask]) -> None:
        assert isinstance(task.target, ObjectRef)
        instance = task.target.instance
        same_object = state.seat is not None and state.seat.object_instance == instance
        if state.posture != "stand" and not same_object:
            self._stand_up(task, state, out, inserted=True)
        target = self.target(instance, task.action, state.xy, task.target.part)
        if state.posture == "stand" and np.linalg.norm(state.xy - target.approach_xy) > self.config.approach_tolerance:
            self._walk(task, None, state, out, inserted=True, approach=target)
        start_pelvis = np.array([*state.xy, self._pelvis_z(state)])
        speed = self.config.timing.speed(task.action, self.rng)
        out.append(PlannedTask(task.action, task, False, state.xy.copy(), state.heading_deg, target.pelvis[:2].copy(),
                               target.heading_deg, target=target, goal_params=target.params, goal_pelvis=target.pelvis.copy(),
                               duration=float(np.linalg.norm(target.pelvis - start_pelvis)) / speed,
                               hold_frames=self.config.timing.hold(task.action, self.rng), object_instance=instance,
                               fps=self.config.timing.fps))
        state.xy, state.heading_deg = target.pelvis[:2].copy(), target.heading_deg
        state.posture, state.seat, state.pelvis_z = task.action, target, float(target.pelvis[2])

    def _stand_up(self, task: Task, state: _State, out: list[PlannedTask], inserted: bool) -> None:
        seat = state.seat
        assert seat is not None
        heading = seat.approach_heading_deg
        params = self.standing(seat.leave_xy, heading)
        pelvis = self.pelvis_of(params)
        speed = self.config.timing.speed("stand_up", self.rng)
        out.append(PlannedTask("stand_up", task, inserted, state.xy.copy(), state.heading_deg, seat.leave_xy.copy(), heading,
                               target=None, goal_params=params, goal_pelvis=pelvis,
                               duration=float(np.linalg.norm(pelvis - seat.pelvis)) / speed, object_instance=seat.object_instance,
                               fps=self.config.timing.fps))
        state.xy, state.heading_deg = seat.leave_xy.copy(), heading
        state.posture, state.seat, state.pelvis_z = "stand", None, float(pelvis[2])

    def pelvis_of(self, params: np.ndarray | None) -> np.ndarray | None:
        """``(3,)`` world pelvis of body parameters ``(69,)`` (None for None)."""
        if params is None:
            return None
        return np.asarray(self.body_model.joints(params[None])[0, 0].detach().cpu().numpy(), float)

    def _pelvis_z(self, state: _State) -> float:
        if math.isfinite(state.pelvis_z):
            return state.pelvis_z
        return float(self.pelvis_of(self.standing(state.xy, state.heading_deg))[2])


def plan_tasks(scene: Scene | None, occ: SceneOccupancy, tasks: Sequence[Task], start_frame: BodyFrame | Sequence[float],
               body_model=None, **kwargs) -> list[PlannedTask]:
    """Plan ``tasks`` in a scene from a standing start (see :class:`Planner` for the
    keyword arguments: ``sdf``, ``navigator``, ``catalog``, ``config``, ``rng``)."""
    return Planner(scene, occ, body_model, **kwargs).plan(tasks, start_frame)


def plan_instructions(text: str, scene: Scene | None, occ: SceneOccupancy, start_frame: BodyFrame | Sequence[float],
                      body_model=None, **kwargs) -> list[PlannedTask]:
    """Parse ``text`` (:func:`~ssomotion.synthesis.instructions.parse_instructions`) and
    plan it (:func:`plan_tasks`)."""
    planner = Planner(scene, occ, body_model, **kwargs)
    start_xy = start_frame.pelvis[:2] if isinstance(start_frame, BodyFrame) else list(start_frame)[:2]
    return planner.plan(parse_instructions(text, planner.catalog, origin_xy=start_xy), start_frame)
