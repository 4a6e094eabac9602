"""Whole-motion figures of one synthesised sample: what a person watching it sees.

The paper's metrics (:mod:`ssomotion.evaluation.metrics`) score means and end points; these
figures score the whole body in every frame (ours, for the gates of
:mod:`ssomotion.evaluation.gates`). Per sample, in metres, seconds and degrees:

* every task: ``depth_objects`` / ``depth_floor``, the deepest vertex of the worst frame into
  the furniture and walls / under the floor (:mod:`ssomotion.penetration`);
  ``speed_max`` (m/s) and ``acc_max`` (m/s^2), the pelvis' fastest frame and its largest
  acceleration (forward and second differences at the motion's fps); ``foot_speed_max``
  (m/s), the fastest foot joint of any frame (:func:`ssomotion.data.checks.foot_speed`: a
  foot that jumps across the floor between two frames); ``lean_back_max``, the
  most the trunk leans back from the vertical in any frame, degrees (:func:`lean_back`);
  ``timeout`` 1.0 when a task of the sample hit its round cap;
* sit (with a seat: polygon, height, front): ``facing_err`` between the final body facing
  and the seat's front; ``over_surface`` 1.0 when the final pelvis is over the seat polygon;
  ``pelvis_height`` of the final pelvis above the seat surface; ``task_time``, the motion's
  seconds from arrival at the approach pose (the first frame of the sit) to its end;
  ``foot_slide``, the most a flat foot glides over the floor from that arrival on, metres
  (:func:`ssomotion.data.checks.foot_slide`: a person steps back to a seat; the feet do not
  skate there);
* lie (with a bed polygon): ``over_surface``, ``task_time`` and ``final_depth``, the final
  frame's deepest vertex into the furniture.

The body's facing is horizontal and perpendicular to its hips: ``(left hip - right hip) x z``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import torch

from ssomotion.body import posture
from ssomotion.body.skeleton import PELVIS
from ssomotion.data.checks import foot_slide, foot_speed, lean_back, pelvis_acceleration, pelvis_speed
from ssomotion.evaluation.metrics import distance_to_polygon
from ssomotion.penetration import PenetrationMeasure, PenetrationProfile, vertex_penetration


@dataclass(frozen=True)
class Surface:
    """The seat / bed an interaction ends on.

    Attributes:
        polygon: ``(K, 2)`` its outline in the plane, metres (None: unknown).
        height: its surface height, metres.
        front: ``(2,)`` unit vector a sitter faces (None: unknown, or a bed).
    """

    polygon: np.ndarray | None
    height: float
    front: np.ndarray | None = None


@dataclass(frozen=True)
class SampleInfo:
    """What the rollout says of one sample besides its motion.

    Attributes:
        timed_out: a task of the sample hit its round cap.
        actions: ``(T,)`` the action of each frame ("walk", "sit", ...; empty: unknown).
    """

    timed_out: bool = False
    actions: tuple[str, ...] = ()


def facing(joints: np.ndarray) -> np.ndarray:
    """``(..., 2)`` unit horizontal facing of joints ``(..., J, 3)``: ``(left - right hip) x z``
    (:func:`ssomotion.body.posture.facing`, numpy in and out)."""
    return posture.facing(torch.as_tensor(np.asarray(joints, np.float64))).numpy()


def angle_between(a: Sequence[float], b: Sequence[float]) -> float:
    """Degrees between two plane vectors, in [0, 180]."""
    a, b = np.asarray(a, float)[:2], np.asarray(b, float)[:2]
    c = float(np.dot(a, b) / max(np.linalg.norm(a) * np.linalg.norm(b), 1e-12))
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def arrival_frame(actions: Sequence[str], action: str) -> int:
    """The first frame of ``action`` (0 when the actions are unknown or never it)."""
    for i, a in enumerate(actions):
        if a == action:
            return i
    return 0


def _every_frame(joints: np.ndarray, vertices: np.ndarray, info: SampleInfo, measure: PenetrationMeasure,
                 fps: float) -> tuple[dict[str, float], PenetrationProfile]:
    """The every-task figures and the per-frame penetration profile they came from."""
    prof = vertex_penetration(vertices, measure)
    pelvis = np.asarray(joints)[:, PELVIS]
    speed = pelvis_speed(pelvis, fps)
    acc = pelvis_acceleration(pelvis, fps)
    figures = {
        "lean_back_max": float(lean_back(joints).max()) if len(joints) else 0.0,
        "depth_objects": prof.objects.max_depth,
        "depth_floor": prof.floor.max_depth,
        "speed_max": float(speed.max()) if len(speed) else 0.0,
        "acc_max": float(acc.max()) if len(acc) else 0.0,
        "foot_speed_max": float(foot_speed(joints, fps).max()) if len(joints) > 1 else 0.0,
        "timeout": 1.0 if info.timed_out else 0.0,
    }
    return figures, prof


def motion_figures(joints: np.ndarray, vertices: np.ndarray, info: SampleInfo = SampleInfo(), *,
                   measure: PenetrationMeasure, fps: float) -> dict[str, float]:
    """The every-task figures (module docstring) of joints ``(T, J, 3)`` and vertices ``(T, V, 3)``."""
    return _every_frame(joints, vertices, info, measure, fps)[0]


def interaction_figures(action: str, joints: np.ndarray, vertices: np.ndarray, info: SampleInfo = SampleInfo(), *,
                        measure: PenetrationMeasure, fps: float, surface: Surface | None) -> dict[str, float]:
    """The figures of a sit / lie sample (module docstring); ``surface`` None gives only the
    every-task figures and ``task_time``."""
    out, prof = _every_frame(joints, vertices, info, measure, fps)
    arrival = arrival_frame(info.actions, action)
    out["task_time"] = (len(joints) - arrival) / fps
    if action == "sit":
        out["foot_slide"] = foot_slide(np.asarray(joints)[arrival:])
    if surface is None:
        return out
    pelvis = np.asarray(joints)[-1, PELVIS]
    if surface.polygon is not None:
        out["over_surface"] = 1.0 if distance_to_polygon(pelvis[:2], surface.polygon) <= 0.0 else 0.0
    if action == "sit":
        out["pelvis_height"] = float(pelvis[2] - surface.height)
        if surface.front is not None:
            out["facing_err"] = angle_between(facing(np.asarray(joints)[-1]), surface.front)
    else:
        out["final_depth"] = float(prof.objects.depth[-1])
    return out


def locomotion_figures(joints: np.ndarray, vertices: np.ndarray, info: SampleInfo = SampleInfo(), *,
                       measure: PenetrationMeasure, fps: float) -> dict[str, float]:
    """The figures of a walk sample."""
    return motion_figures(joints, vertices, info, measure=measure, fps=fps)


__all__ = ["Surface", "SampleInfo", "pelvis_speed", "pelvis_acceleration", "facing", "lean_back", "angle_between", "arrival_frame",
           "motion_figures", "interaction_figures", "locomotion_figures"]
