"""Offsets of a motion spread over frames: round boundaries and landings (*ours*).

Each pass here adds, per frame ``t``, a weighted share ``w[t]`` of one pose offset to a
motion ``(N, 69)`` (orient, 21 body joints, translation; axis-angle in radians, metres):
every joint rotation is left-multiplied by the offset rotation scaled to ``w[t]`` of its
angle, the translation gets ``w[t]`` of the offset translation. SMPL-X rotates the body
about its pelvis, so an orient offset turns the body in place.

- :func:`inertialise`: a new round's frames start exactly where the history ends -- the
  offset between the history's last frame and the round's own version of it decays to
  zero over ``frames`` frames (smoothstep: the velocity at the boundary is the model's).
  Replaces the official linear overlap blend, which keeps the round's own version of the
  history for the first new frame and so jumps where the two disagree.
- :func:`land`: the last frames of a motion bend onto a pose (the offset to it rises from
  zero to one over ``frames`` frames), so a sit or lie-down round ends in its target pose
  (the official code in-paints it only while t >= 50, and the shipped model does not reach
  it on its own).
- :func:`turn_to`: the same with a yaw about +z only, so a walk that reaches its approach
  spot ends with the approach heading (back to the seat), turning in place over its last
  frames.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from ssomotion.body.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from ssomotion.conventions import NUM_BODY_JOINTS, POSE_DIM, TRANSL


def smoothstep(u: np.ndarray) -> np.ndarray:
    """``3u^2 - 2u^3`` of ``u`` clipped to [0, 1]."""
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3 - 2 * u)


def _rotations(params: np.ndarray) -> torch.Tensor:
    """``(N, 22, 3, 3) float64`` joint rotations of ``params (N, 69)``."""
    return axis_angle_to_matrix(torch.as_tensor(np.asarray(params, np.float64)[:, :POSE_DIM].reshape(-1, NUM_BODY_JOINTS, 3)))


def pose_offset(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The offset taking pose ``src (69,)`` to ``dst (69,)``: ``(22, 3)`` axis-angle of
    ``R_dst R_src^T`` per joint and ``(3,)`` translation ``dst - src``."""
    r = _rotations(np.stack([src, dst]))
    off = r[1] @ r[0].transpose(-1, -2)
    return matrix_to_axis_angle(off).numpy(), np.asarray(dst, np.float64)[TRANSL] - np.asarray(src, np.float64)[TRANSL]


def apply_offset(params: np.ndarray, rot: np.ndarray, trans: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """``(N, 69)`` ``params`` with ``weights (N,)`` shares of the offset ``rot (22, 3)``
    (axis-angle per joint) and ``trans (3,)`` added (see the module docstring)."""
    p = np.asarray(params, np.float64)
    w = np.asarray(weights, np.float64).reshape(-1)
    scaled = axis_angle_to_matrix(torch.as_tensor(w[:, None, None] * np.asarray(rot, np.float64)[None]))  # (N, 22, 3, 3)
    r = scaled @ _rotations(p)
    out = p.copy()
    out[:, :POSE_DIM] = matrix_to_axis_angle(r).numpy().reshape(-1, POSE_DIM)
    out[:, TRANSL] = p[:, TRANSL] + w[:, None] * np.asarray(trans, np.float64)[None]
    keep = w == 0  # untouched frames keep their exact numbers (and axis-angle branch)
    out[keep] = p[keep]
    return out


def inertialise(history_last: np.ndarray, new: np.ndarray, h: int, frames: int) -> np.ndarray:
    """``(S, 69)`` round ``new`` whose frames ``h..`` start from ``history_last (69,)``
    instead of the round's own frame ``h - 1``: frame ``h`` takes the whole offset between
    the two, which then decays to zero over ``frames`` frames. Frames ``< h`` (the round's history) come back as they are."""
    rot, trans = pose_offset(new[h - 1], history_last)
    t = np.arange(len(new)) - h  # 0 at the first new frame, which takes the whole offset
    w = np.where(t >= 0, 1.0 - smoothstep(t / max(frames, 1)), 0.0)
    return apply_offset(new, rot, trans, w)


def land(motion: np.ndarray, target: np.ndarray, frames: int) -> np.ndarray:
    """``(N, 69)`` ``motion`` whose last frame is ``target (69,)``: the offset from its last
    frame rises from 0 to 1 over its last ``frames`` frames."""
    rot, trans = pose_offset(motion[-1], target)
    return apply_offset(motion, rot, trans, _rise(len(motion), frames))


def turn_to(motion: np.ndarray, heading_deg: float, current_deg: float, frames: int) -> np.ndarray:
    """``(N, 69)`` ``motion`` turned about +z over its last ``frames`` frames from the
    heading ``current_deg`` of its last frame to ``heading_deg`` (the shorter way)."""
    d = (heading_deg - current_deg + 180.0) % 360.0 - 180.0
    rot = np.zeros((NUM_BODY_JOINTS, 3))
    rot[0, 2] = math.radians(d)
    return apply_offset(motion, rot, np.zeros(3), _rise(len(motion), frames))


def rise_frames(n: int, frames: int) -> int:
    """How many of the last frames of an ``n``-frame motion an offset rising over ``frames``
    frames (:func:`turn_to`, :func:`land`) moves: ``frames``, at least 1 and at most ``n - 1``."""
    return max(min(frames, n - 1), 1)


def _rise(n: int, frames: int) -> np.ndarray:
    """``(n,)`` weights: 0 up to the last ``frames`` frames, then smoothstep up to 1 at the end."""
    frames = rise_frames(n, frames)
    t = np.arange(n) - (n - 1 - frames)
    return smoothstep(t / frames)
