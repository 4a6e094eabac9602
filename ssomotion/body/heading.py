"""Headings on the floor, in radians: one convention for the whole project.

A heading is the yaw of a body's (or an object's) front about the world up axis (+z):
0 faces world +y, counter-clockwise positive, so ``pi / 2`` faces -x. The SMPL-X rest
body faces +y after the Y-up -> Z-up turn, so a global orient of ``(0, 0, h)`` about +z
faces heading ``h``. Degrees appear only at the edges (the CLI's ``--start X,Y,DEG``, the
viewer's panels, and the ``*_deg`` fields that carry them); they convert with
``math.radians`` / ``math.degrees``.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np


def heading_of(direction: np.ndarray | Sequence[float]) -> np.ndarray | float:
    """Heading (rad) of floor directions ``(..., >= 2)`` (x, y used; need not be unit);
    a float for one direction."""
    d = np.asarray(direction, dtype=np.float64)
    out = np.arctan2(-d[..., 0], d[..., 1])
    return float(out) if out.ndim == 0 else out


def direction_of(heading: float) -> np.ndarray:
    """``(2,)`` unit floor direction of a heading in radians (inverse of :func:`heading_of`)."""
    return np.array([-math.sin(heading), math.cos(heading)])


def heading_of_orient(orient: np.ndarray | Sequence[float], axis: int = 2) -> np.ndarray | float:
    """Heading (rad) of the SMPL-X rest-frame axis ``axis`` after global orients ``orient
    (..., 3)`` (axis-angle, Z-up world): 2 (+z) is the body's front, 1 (+y) its up, toward the
    head (the way a lying body points). A float for one orient."""
    import torch

    from ssomotion.body.rotations import axis_angle_to_matrix

    r = axis_angle_to_matrix(torch.as_tensor(np.asarray(orient, np.float64))).numpy()
    return heading_of(r[..., :, axis])


def heading_towards(src: Sequence[float], dst: Sequence[float]) -> float:
    """Heading (rad) of the floor direction ``src -> dst`` (x, y used; 0 for one point)."""
    return heading_of(np.asarray(dst, np.float64)[:2] - np.asarray(src, np.float64)[:2])


def wrap_angle(a: float) -> float:
    """Angle ``a`` (rad) in (-pi, pi]."""
    w = math.remainder(float(a), 2 * math.pi)
    return math.pi if w == -math.pi else w
