"""Trivial baselines of the benchmarks: what a system that only knows the goal scores.

Every function returns motion parameters ``(T, 69) float32`` (orient 3, body pose 63,
translation 3) in the Z-up world, at ``fps`` frames per second:

* :func:`straight_walk` (locomotion): the start's standing pose, turned to face the goal,
  slid in a straight line at constant speed from the start to the goal (through any
  furniture on the way; the feet do not step);
* :func:`interpolate_poses` / :func:`straight_interaction` (sit / lie): a linear
  interpolation (translation linear, joint rotations by slerp) from the start pose to the
  planner's target pose over the plan's duration, then the target held for the plan's hold;
* :func:`straight_prediction` (prediction): the given first pose slid in a straight line to
  the window's goal (pelvis) over the window.

The body pose is never animated: these are floors for the learned model, not competitors.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
import torch

from ssomotion.body.rotations import slerp_axis_angle
from ssomotion.errors import ValueRangeError
from ssomotion.model.config import FPS, MOTION_DIM, NUM_JOINTS, POSE_DIM, TRANSL
from ssomotion.synthesis.config import DEFAULT_TIMING
from ssomotion.body.heading import heading_of
from ssomotion.synthesis.plan import PlannedTask
from ssomotion.synthesis.targets import standing_params


def constant_speed_frames(length: float, speed: float, fps: float = FPS) -> int:
    """Frames of a constant-speed move of ``length`` metres at ``speed`` m/s: the nearest
    whole number to ``length / speed * fps`` (so ``frames / fps`` is the move's time to
    within half a frame), at least 2 (a start and an end)."""
    if speed <= 0 or fps <= 0 or length < 0:
        raise ValueRangeError(f"a constant-speed move needs speed > 0, fps > 0 and length >= 0, got {speed}, {fps}, {length}")
    return max(2, int(round(length / speed * fps)))


def slide(params: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """``(T, 69)``: the pose ``params (69,)`` translated by each of ``offsets (T, 3)`` metres."""
    p = np.asarray(params, np.float64).reshape(MOTION_DIM)
    out = np.repeat(p[None], len(offsets), axis=0)
    out[:, TRANSL] += np.asarray(offsets, np.float64)
    return out.astype(np.float32)


def line_offsets(start_xy: Sequence[float], goal_xy: Sequence[float], frames: int) -> np.ndarray:
    """``(frames, 3)`` horizontal offsets from ``start_xy``, evenly spaced along the segment
    to ``goal_xy`` (the first 0, the last the whole segment)."""
    d = np.asarray(goal_xy, np.float64)[:2] - np.asarray(start_xy, np.float64)[:2]
    w = np.linspace(0.0, 1.0, frames)[:, None]
    return np.concatenate([w * d, np.zeros((frames, 1))], axis=1)


def straight_walk(body_model, start_xy: Sequence[float], goal_xy: Sequence[float], floor_z: float,
                  speed: float | None = None, fps: float = FPS) -> np.ndarray:
    """The locomotion baseline: a standing pose at ``start_xy`` facing ``goal_xy``, slid to
    ``goal_xy`` in a straight line at ``speed`` m/s (default: the middle of the planner's walk
    speeds), soles on ``floor_z``. The pelvis is exactly above the goal on the last frame;
    ``T = constant_speed_frames(|goal - start|, speed, fps)``."""
    speed = DEFAULT_TIMING.speed("walk") if speed is None else float(speed)
    start, goal = np.asarray(start_xy, np.float64)[:2], np.asarray(goal_xy, np.float64)[:2]
    length = float(np.linalg.norm(goal - start))
    heading = math.degrees(heading_of(goal - start)) if length > 1e-9 else 0.0
    pose = standing_params(body_model, start, heading, floor_z)
    return slide(pose, line_offsets(start, goal, constant_speed_frames(length, speed, fps)))


def interpolate_poses(start_params: np.ndarray, goal_params: np.ndarray, frames: int, hold: int = 0) -> np.ndarray:
    """``(frames + hold, 69)``: ``start_params`` to ``goal_params`` (each ``(69,)``) in
    ``frames`` frames (both ends included; translation linear, every joint rotation by
    slerp), then ``goal_params`` held ``hold`` more frames."""
    if frames < 2 or hold < 0:
        raise ValueRangeError(f"pose interpolation needs frames >= 2 and hold >= 0, got {frames}, {hold}")
    a = torch.as_tensor(np.asarray(start_params, np.float64).reshape(MOTION_DIM))
    b = torch.as_tensor(np.asarray(goal_params, np.float64).reshape(MOTION_DIM))
    w = torch.linspace(0.0, 1.0, frames, dtype=torch.float64)
    rot = slerp_axis_angle(a[:POSE_DIM].reshape(1, NUM_JOINTS, 3), b[:POSE_DIM].reshape(1, NUM_JOINTS, 3), w[:, None])
    transl = (1 - w)[:, None] * a[TRANSL] + w[:, None] * b[TRANSL]
    moving = torch.cat([rot.reshape(frames, POSE_DIM), transl], dim=1).numpy()
    held = np.repeat(moving[-1:], hold, axis=0)
    return np.concatenate([moving, held]).astype(np.float32)


def straight_interaction(start_params: np.ndarray, plan: Sequence[PlannedTask], fps: float = FPS) -> np.ndarray:
    """The sit / lie baseline: :func:`interpolate_poses` from ``start_params`` to the target
    pose of the plan's last sit / lie, over the plan's whole duration (walk included, at the
    planner's speeds) and then its hold frames."""
    targets = [t for t in plan if t.action in ("sit", "lie") and t.goal_params is not None]
    if not targets:
        raise ValueRangeError("the interaction baseline needs a plan with a sit / lie target pose")
    seconds = sum(t.duration for t in plan)
    return interpolate_poses(start_params, targets[-1].goal_params, max(2, int(math.ceil(seconds * fps))), targets[-1].hold_frames)


def straight_prediction(first_params: np.ndarray, pelvis_xy: Sequence[float], goal_xy: Sequence[float], frames: int) -> np.ndarray:
    """The prediction baseline: the first pose ``(69,)``, whose pelvis is above
    ``pelvis_xy``, slid horizontally to ``goal_xy`` (the window's goal pelvis, in the same
    frame) in ``frames`` frames (the first is the given pose)."""
    if frames < 2:
        raise ValueRangeError(f"the prediction baseline needs frames >= 2, got {frames}")
    return slide(first_params, line_offsets(pelvis_xy, goal_xy, frames))
