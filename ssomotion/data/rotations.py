"""Small batched rotation helpers in numpy (float64) for the data pipeline.

Matrices act on column vectors. ``(..., 3, 3)`` arrays broadcast over leading dims.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def rot_z(angle: np.ndarray | float) -> np.ndarray:
    """``(..., 3, 3)`` rotation by ``angle`` radians about +z."""
    a = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([c, -s, z, s, c, z, z, z, o], axis=-1).reshape(*a.shape, 3, 3)


def rot_axis(axis: str, angle: np.ndarray | float) -> np.ndarray:
    """``(..., 3, 3)`` rotation by ``angle`` radians about the x, y or z axis."""
    a = np.asarray(angle, dtype=np.float64)
    v = np.zeros(a.shape + (3,))
    v[..., "xyz".index(axis)] = a
    return from_rotvec(v)


def from_rotvec(v: np.ndarray) -> np.ndarray:
    """``(..., 3)`` axis-angle -> ``(..., 3, 3)``."""
    v = np.asarray(v, dtype=np.float64)
    return Rotation.from_rotvec(v.reshape(-1, 3)).as_matrix().reshape(*v.shape[:-1], 3, 3)


def to_rotvec(r: np.ndarray) -> np.ndarray:
    """``(..., 3, 3)`` -> ``(..., 3)`` axis-angle (angle in [0, pi])."""
    r = np.asarray(r, dtype=np.float64)
    return Rotation.from_matrix(r.reshape(-1, 3, 3)).as_rotvec().reshape(*r.shape[:-2], 3)


def slerp(a: np.ndarray, b: np.ndarray, w: np.ndarray | float) -> np.ndarray:
    """Element-wise ``a exp(w log(a^T b))`` of ``(..., 3, 3)`` rotations, ``w`` broadcastable
    to the leading dims."""
    delta = to_rotvec(np.swapaxes(a, -1, -2) @ b)
    return a @ from_rotvec(delta * np.asarray(w, dtype=np.float64)[..., None])


def shortest_arc(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``(..., 3, 3)`` the smallest rotation taking direction ``u (..., 3)`` to ``v``."""
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    v = v / np.linalg.norm(v, axis=-1, keepdims=True)
    axis = np.cross(u, v)
    s = np.linalg.norm(axis, axis=-1, keepdims=True)
    c = np.sum(u * v, axis=-1, keepdims=True)
    angle = np.arctan2(s, c)
    # opposite vectors: any axis perpendicular to u
    perp = np.cross(u, np.where(np.abs(u[..., :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]))
    axis = np.where(s > 1e-9, axis / np.maximum(s, 1e-12), perp / np.linalg.norm(perp, axis=-1, keepdims=True))
    return from_rotvec(axis * angle)


def frame_from(primary: np.ndarray, secondary: np.ndarray) -> np.ndarray:
    """``(..., 3, 3)`` orthonormal frame (columns) whose first axis is ``primary`` and whose
    second lies in the plane of ``primary`` and ``secondary`` (Gram-Schmidt)."""
    a = primary / np.linalg.norm(primary, axis=-1, keepdims=True)
    b = secondary - np.sum(secondary * a, axis=-1, keepdims=True) * a
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    return np.stack([a, b, np.cross(a, b)], axis=-1)


def align_two(u1: np.ndarray, u2: np.ndarray, v1: np.ndarray, v2: np.ndarray) -> np.ndarray:
    """``(..., 3, 3)`` rotation taking ``u1`` exactly to ``v1`` and ``u2`` as close as
    possible to ``v2``."""
    return frame_from(v1, v2) @ np.swapaxes(frame_from(u1, u2), -1, -2)
