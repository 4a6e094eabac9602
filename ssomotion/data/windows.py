"""Fixed-length training windows cut from clips, canonicalised to their first frame.

A window is ``WINDOW = 30`` frames at 30 fps. Canonical frame of a window: its first frame's
pelvis above the origin (height kept) and the body facing +y (x = right hip - left hip made
horizontal), exactly as :meth:`ssomotion.body.motion.Motion.canonicalize`; world points map
back by ``x_world = Rz(heading) x_canonical + (pelvis_x, pelvis_y, 0)`` with the anchor
:class:`~ssomotion.occupancy.frame.BodyFrame` ``(pelvis, heading)`` of the first frame.

Everything is vectorised over windows: one forward-kinematics pass per clip, then rigid
transforms of parameters and joints (exact: the world move of a posed body).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import numpy as np
import torch

from ssomotion.body.motion import Motion
from ssomotion.conventions import MOTION_DIM, ORIENT, ROUND_FRAMES, TRANSL
from ssomotion.data import rotations as rot
from ssomotion.data.labels import ACTION_ID
from ssomotion.occupancy.frame import BodyFrame

WINDOW = ROUND_FRAMES  # a training window is one model round
BASE_STRIDE = 15
PAIRED_STRIDE = 5
#: Direction hints: per-joint goal - current, norm clipped to 1 (``eps`` keeps 0 at 0).
HINT_EPS = 1e-6


def window_starts(n_frames: int, length: int = WINDOW, stride: int = BASE_STRIDE) -> np.ndarray:
    """``(N,)`` first frames of the windows of a clip (empty when it is shorter)."""
    if n_frames < length:
        return np.zeros(0, dtype=np.int64)
    return np.arange(0, n_frames - length + 1, stride, dtype=np.int64)


def majority_action(actions) -> str:
    """The most frequent non-empty label of a window ("" when none); ties go to the earliest."""
    counts = Counter(a for a in actions if a)
    if not counts:
        return ""
    best = max(counts.values())
    return next(a for a in actions if a and counts[a] == best)


def clip_norm(d: np.ndarray, eps: float = HINT_EPS) -> np.ndarray:
    """``d_n = (min(|d|, 1) + eps) / (|d| + eps) * d`` along the last axis."""
    n = np.linalg.norm(d, axis=-1, keepdims=True)
    return (np.minimum(n, 1.0) + eps) / (n + eps) * d


def direction_hint(goal_joints: np.ndarray, joints0: np.ndarray, pelvis_only: bool) -> np.ndarray:
    """``(..., 66) float32`` hint at the anchor frame: per joint ``goal - current``, norm
    clipped; with ``pelvis_only`` (walking) the pelvis difference repeated for all 22 joints.

    goal_joints: ``(..., 22, 3)`` (for walking only the pelvis row is used); joints0:
    ``(..., 22, 3)`` the anchor frame's joints, both in the same (canonical) frame."""
    d = goal_joints - joints0
    if pelvis_only:
        d = np.broadcast_to(d[..., :1, :], d.shape)
    return clip_norm(d).reshape(*d.shape[:-2], -1).astype(np.float32)


def rest_pelvis(body_model) -> np.ndarray:
    """``(3,)`` the body model's rest pelvis ``J0`` (the centre of ``global_orient``)."""
    with torch.no_grad():
        return body_model.rest_pelvis().double().cpu().numpy().reshape(3)


def move_params(params: np.ndarray, r: np.ndarray, t: np.ndarray, j0: np.ndarray) -> np.ndarray:
    """Batched rigid world move ``x -> r x + t`` of motion vectors: ``params (..., T, 69)``,
    ``r (..., 3, 3)``, ``t (..., 3)``; ``orient' = r orient``, ``transl' = r (J0 + transl) + t
    - J0`` (as :meth:`Motion.transformed`)."""
    params = np.asarray(params, dtype=np.float64)
    out = params.copy()
    orient = rot.from_rotvec(params[..., ORIENT])
    out[..., ORIENT] = rot.to_rotvec(r[..., None, :, :] @ orient)
    out[..., TRANSL] = np.einsum("...ij,...tj->...ti", r, j0 + params[..., TRANSL]) + t[..., None, :] - j0
    return out


def anchor_frames(joints: np.ndarray, starts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Anchor pelvis ``(N, 3)`` and heading ``(N,)`` (radians; see
    :class:`~ssomotion.occupancy.frame.BodyFrame`) at each window's first frame."""
    j = joints[starts]
    x = j[:, 2] - j[:, 1]
    return j[:, 0].copy(), np.arctan2(x[:, 1], x[:, 0])


def to_canonical(heading: np.ndarray, pelvis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(R (N, 3, 3), t (N, 3))`` of the world -> canonical move of each anchor."""
    r = rot.rot_z(-heading)
    flat = pelvis * np.array([1.0, 1.0, 0.0])
    return r, -np.einsum("nij,nj->ni", r, flat)


@dataclass
class Windows:
    """Windows of one clip (N of them), canonical at their first frame.

    Attributes:
        motion: ``(N, 30, 69) float32``; joints: ``(N, 30, 22, 3) float32``;
        action: ``(N,) int8`` (majority label, -1 when unlabelled); start: ``(N,)`` first
        frames in the clip; anchor_pelvis ``(N, 3)`` / anchor_heading ``(N,)``: the world
        anchor frame of each window.
    """

    motion: np.ndarray
    joints: np.ndarray
    action: np.ndarray
    start: np.ndarray
    anchor_pelvis: np.ndarray
    anchor_heading: np.ndarray

    def __len__(self) -> int:
        return len(self.start)

    def anchor(self, i: int) -> BodyFrame:
        return BodyFrame(self.anchor_pelvis[i], float(self.anchor_heading[i]))


def cut_windows(motion: Motion, body_model, stride: int = BASE_STRIDE, joints: np.ndarray | None = None,
                length: int = WINDOW) -> Windows:  # fmt: skip
    """All ``length``-frame windows of ``motion`` at ``stride``, canonicalised. ``joints``:
    the clip's world joints ``(T, 22, 3)`` if already computed."""
    starts = window_starts(len(motion), length, stride)
    joints = motion.joints(body_model).astype(np.float64) if joints is None else np.asarray(joints, dtype=np.float64)
    if len(starts) == 0:
        empty = np.zeros((0, length, MOTION_DIM), np.float32)
        return Windows(empty, np.zeros((0, length, 22, 3), np.float32), np.zeros(0, np.int8), starts, np.zeros((0, 3)), np.zeros(0))
    idx = starts[:, None] + np.arange(length)[None]
    pelvis, heading = anchor_frames(joints, starts)
    r, t = to_canonical(heading, pelvis)
    params = move_params(motion.params[idx], r, t, rest_pelvis(body_model))
    jw = np.einsum("nij,ntkj->ntki", r, joints[idx]) + t[:, None, None, :]
    actions = np.array([ACTION_ID.get(majority_action(motion.actions[s : s + length]), -1) for s in starts], dtype=np.int8)
    return Windows(params.astype(np.float32), jw.astype(np.float32), actions, starts, pelvis, heading)


def window_goals(w: Windows, action_names: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Goal pelvis ``(N, 3)`` and direction hint ``(N, 66)`` of motion-only windows, from the
    window itself: walking heads for its last-frame pelvis (pelvis-only hint); the other
    actions for their last-frame pose (per-joint hint)."""
    last = w.joints[:, -1].astype(np.float64)
    first = w.joints[:, 0].astype(np.float64)
    walk = np.array([a == "walk" for a in action_names])
    hint = np.where(walk[:, None], direction_hint(last, first, True), direction_hint(last, first, False))
    return last[:, 0].astype(np.float32), hint.astype(np.float32)
