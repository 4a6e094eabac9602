"""Numbers of the synthesis planner (navigation, timing, target poses), held once.

Sources: the official SSOMotion code (``tools/navigation_tools.py``: navmesh agent radii;
``tools/motion_tools.py``: the standing pose placed 0.8-1.0 m in front of a seat before
sitting and 0.6-0.8 m after standing up; the demo speeds and holds in
``official-code-facts.md``, "Long-term rollout and guidance"). Numbers marked *ours* are
choices of this re-implementation (the paper used DIMOS navmeshes and COINS poses).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

import numpy as np

from ssomotion.conventions import FPS
from ssomotion.errors import ValueRangeError
from ssomotion.semantics.groups import FLOOR_CLASSES

Range = tuple[float, float]


def pick(rng_range: Range, rng: np.random.Generator | None) -> float:
    """The middle of ``rng_range`` without ``rng`` (deterministic), else a uniform draw."""
    lo, hi = rng_range
    return (lo + hi) / 2 if rng is None else float(rng.uniform(lo, hi))


@dataclass(frozen=True)
class NavigationConfig:
    """Walkable map from the SSO.

    Attributes:
        radii: agent radius per navmesh name, metres (official: loose 0.2, middle 0.12,
            tight 0.06); planning tries them in this order.
        obstacle_band: heights above the floor, metres, in which any occupied voxel blocks
            a floor cell (*ours*: 0.1-1.8 m, a body's height range above its feet).
        support_band: an occupied voxel within this distance of the floor height counts as
            floor under a cell, metres (*ours*).
        floor_labels: classes whose voxels give the floor height.
        fill_holes: floor gaps up to this size (metres) are closed before erosion (*ours*;
            scans have small holes).
        start_snap: a start this far (metres) from a walkable cell is moved onto it.
        goal_snap: a goal this far (metres) from a reachable cell is moved onto it; farther
            is an unreachable-goal error (*ours*).
        comfort: paths keep this clearance from obstacles where the room allows, metres
            (*ours*: a body with swinging arms is ~0.3 m wide each side of its pelvis, so a
            shortest path hugging the loose map's 0.2 m edge brushes the furniture).
        comfort_weight: a path step onto a cell with clearance ``c < comfort`` costs
            ``1 + comfort_weight * (comfort - c) / comfort`` times its length (0: shortest).
    """

    radii: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({"loose": 0.2, "middle": 0.12, "tight": 0.06}))
    obstacle_band: Range = (0.1, 1.8)
    support_band: float = 0.1
    floor_labels: tuple[str, ...] = FLOOR_CLASSES
    fill_holes: float = 0.08
    start_snap: float = 0.6
    goal_snap: float = 1.5
    comfort: float = 0.4
    comfort_weight: float = 3.0

    def radius(self, radius: str | float) -> tuple[str, float]:
        """``(name, metres)`` of a navmesh name or a number of metres."""
        if isinstance(radius, str):
            if radius not in self.radii:
                raise ValueRangeError(f"unknown agent radius {radius!r}; expected one of {', '.join(self.radii)} or metres")
            return radius, float(self.radii[radius])
        r = float(radius)
        if not (np.isfinite(r) and r >= 0):
            raise ValueRangeError(f"agent radius must be a number of metres >= 0, got {radius!r}")
        return f"{r:g}m", r


@dataclass(frozen=True)
class TimingConfig:
    """How fast each action's waypoints are passed (official demo settings).

    Attributes:
        speeds: action -> ``(low, high)`` speed range, m/s (walk 0.7-1.1, sit 0.45-0.6,
            stand_up 0.75-0.85, lie 0.45-0.65); the middle is used unless an rng is given.
        hold_frames: ``(low, high)`` frames a sit / lie target pose is held.
        fps: frames per second of the motion.
    """

    speeds: Mapping[str, Range] = field(default_factory=lambda: MappingProxyType(
        {"walk": (0.7, 1.1), "sit": (0.45, 0.6), "stand_up": (0.75, 0.85), "lie": (0.45, 0.65)}))
    hold_frames: tuple[int, int] = (5, 10)
    fps: float = float(FPS)

    def speed(self, action: str, rng: np.random.Generator | None = None) -> float:
        if action not in self.speeds:
            raise ValueRangeError(f"no speed for action {action!r}; expected one of {', '.join(self.speeds)}")
        return pick(self.speeds[action], rng)

    def hold(self, action: str, rng: np.random.Generator | None = None) -> int:
        """Frames the target pose of ``action`` is held (0 for walk / stand_up)."""
        if action not in ("sit", "lie"):
            return 0
        lo, hi = self.hold_frames
        return int(round((lo + hi) / 2)) if rng is None else int(rng.integers(lo, hi + 1))


@dataclass(frozen=True)
class SurfaceConfig:
    """Seat / bed surfaces found in the SSO when an object has no annotated surfaces (*ours*).

    Attributes:
        seat_band: heights above the floor of a seat's top, metres.
        lie_band: heights above the floor of a bed's / sofa's top, metres.
        min_seat_area / min_lie_area: smallest usable surface, m^2.
        min_seat_width: narrowest usable seat (its short side), m: an armrest is no seat.
        tall_above: occupancy this far above the surface (metres) is a back-rest / headboard.
        max_seat_depth: a top found in the SSO whose short side is longer than this is a bed:
            sitting on it uses a strip along its edge, metres.
        probe: depth of the strip beyond a surface edge in which occupancy is counted to
            find the free (front) side, metres.
    """

    seat_band: Range = (0.3, 0.8)
    lie_band: Range = (0.3, 0.8)
    min_seat_area: float = 0.06
    min_lie_area: float = 0.8
    min_seat_width: float = 0.25
    tall_above: float = 0.15
    max_seat_depth: float = 1.0
    probe: float = 0.6


@dataclass(frozen=True)
class TargetConfig:
    """Sit / lie target poses and the standing approach pose.

    Attributes:
        approach: distance of the standing approach pose in front of the seated pelvis
            before sitting, metres (*ours*; official ``walk_sit``: 0.8 + U(0, 0.2)). A person
            walks up to the seat and sits down about where the seated feet will be; the
            seated ankles of our target poses are about 0.33 m in front of the pelvis. From
            0.8-1.0 m the shipped model kept the feet where the walk left them while the
            pelvis went back 0.85 m, then slid them in under the knees: a flat foot glided
            0.41-0.67 m in the flagship sit (seeds 0-4; the gate's ``foot_slide`` allows
            0.15). With the refinement's planted-feet term, flagship seeds 0-9 glide at most
            0.060 m from 0.35-0.40 m (final rollout; the feet then travel 0.05-0.30 m) and at
            most 0.145 from 0.40-0.50. An earlier 0.6-0.75 m try, before the refinement and
            the foot lock kept legs out of furniture, put the legs 0.12-0.14 m into the
            demo sofa's front; now the worst flagship furniture depth is 0.061 m.
        approach_max: farther spots are searched, straight in front first, up to this
            distance (m) where none in ``approach`` fits a body.
        leave: the same after standing up (official ``sit_walk``: 0.6 + U(0, 0.2)).
        lie_approach: distance of the standing pose beside a bed from the lying pelvis
            (*ours*: the bed's half width + this is searched outward).
        sit_back: pelvis distance in front of the back edge of a seat polygon, metres (*ours*);
            the pelvis moves forward when the knees would not clear the seat's front edge.
        knee_clearance: the knee joints end at least this far beyond the seat's front edge,
            so the calves hang free of the seat, metres (*ours*).
        lie_head_margin: crown distance from the head edge of a lying surface, metres (*ours*).
        bed_edge_depth: depth of the seat strip along a bed's edge when sitting on a bed (*ours*).
        steps, lr: Adam steps (and rate) of the rigid refinement (translation, yaw).
        rigid_vertices: about this many vertices (a regular subset) in the rigid steps.
        pose_steps: further Adam steps that also move the pose a little (through the body
            model, slower).
        w_penetration, w_contact, w_floor, w_pose, w_shift, w_yaw: loss weights (*ours*).
            The penetration term is a mean over the mesh's vertices: at 100 (with 20 pose
            steps) a lie-down on a sofa shorter than the body kept its ankles 7 cm in the
            arm-rest (337 vertices over 1 cm deep; the gate's final-frame depth failed), and
            targets in 4 of 20 gate seats and beds were 1.6-7 cm deep; at 1000 with 60 pose
            steps all 20 read 0 (the mesh measure), the pelvis at most 1.3 cm higher, at
            about 1.5 s more per target.
        contact_radius: vertices this close (horizontally, metres) to the pelvis are the
            seat / back contact set (sit, lie).
        softmin: temperature of the soft minimum of contact heights, metres.
    """

    approach: Range = (0.35, 0.4)
    approach_max: float = 1.0
    leave: Range = (0.6, 0.8)
    lie_approach: Range = (0.3, 0.5)
    sit_back: float = 0.12
    knee_clearance: float = 0.06
    lie_head_margin: float = 0.12
    bed_edge_depth: float = 0.5
    steps: int = 80
    pose_steps: int = 60
    rigid_vertices: int = 2000
    lr: float = 0.005
    w_penetration: float = 1000.0
    w_contact: float = 3.0
    w_floor: float = 1.0
    w_pose: float = 2.0
    w_shift: float = 1.0
    w_yaw: float = 2.0
    contact_radius: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({"sit": 0.12, "lie": 0.3}))
    softmin: float = 0.01
    surfaces: SurfaceConfig = SurfaceConfig()


DEFAULT_NAVIGATION = NavigationConfig()
DEFAULT_TIMING = TimingConfig()
DEFAULT_TARGET = TargetConfig()
