"""Rotation conversions (torch, batched over leading dims, differentiable), in plain torch.

Conventions: axis-angle = rotation vector (axis * angle, radians); rotation matrices act on
column vectors (``p' = R @ p``); the 6D representation (Zhou et al. 2019) is the first two
**columns** of the matrix, ``(R[:, 0], R[:, 1])`` flattened to 6 numbers, mapped back by
Gram-Schmidt; quaternions are unit ``(x, y, z, w)`` (roma's order).

The formulas are roma's (the tests check them against roma), written here because
``import roma`` imports ``torch._dynamo`` (1.5-3 s at start-up) for its Procrustes helpers,
which no command of ours calls through this module.
"""

from __future__ import annotations

import torch
from torch import Tensor

#: Angles (radians) below which the conversions use Taylor series instead of ratios.
_SMALL_ANGLE = 1e-3


def axis_angle_to_matrix(rotvec: Tensor) -> Tensor:
    """(..., 3) axis-angle -> (..., 3, 3) rotation matrices."""
    return quaternion_to_matrix(axis_angle_to_quaternion(rotvec))


def matrix_to_axis_angle(rotmat: Tensor) -> Tensor:
    """(..., 3, 3) rotation matrices -> (..., 3) axis-angle, angle in [0, pi]."""
    return quaternion_to_axis_angle(matrix_to_quaternion(rotmat))


def matrix_to_6d(rotmat: Tensor) -> Tensor:
    """(..., 3, 3) -> (..., 6): the first two columns, column after column."""
    return rotmat[..., :, :2].transpose(-1, -2).reshape(*rotmat.shape[:-2], 6)


def sixd_to_matrix(sixd: Tensor) -> Tensor:
    """(..., 6) -> (..., 3, 3) by Gram-Schmidt on the two columns (any 6 numbers whose
    halves are not parallel give a rotation)."""
    a, b = sixd[..., :3], sixd[..., 3:]
    x = a / torch.linalg.vector_norm(a, dim=-1, keepdim=True)
    y = b - (x * b).sum(-1, keepdim=True) * x
    y = y / torch.linalg.vector_norm(y, dim=-1, keepdim=True)
    return torch.stack([x, y, torch.linalg.cross(x, y, dim=-1)], dim=-1)


def axis_angle_to_6d(rotvec: Tensor) -> Tensor:
    """(..., 3) -> (..., 6)."""
    return matrix_to_6d(axis_angle_to_matrix(rotvec))


def sixd_to_axis_angle(sixd: Tensor) -> Tensor:
    """(..., 6) -> (..., 3)."""
    return matrix_to_axis_angle(sixd_to_matrix(sixd))


def axis_angle_to_quaternion(rotvec: Tensor) -> Tensor:
    """(..., 3) -> (..., 4) unit quaternions, roma's (x, y, z, w) order."""
    angle = torch.linalg.vector_norm(rotvec, dim=-1, keepdim=True)
    small = angle < _SMALL_ANGLE
    safe = torch.where(small, torch.ones_like(angle), angle)  # no 0/0 in either branch, nor in its gradient
    # sin(angle / 2) / angle, its Taylor series near 0
    scale = torch.where(small, 0.5 - angle * angle / 48.0, torch.sin(safe / 2) / safe)
    return torch.cat([rotvec * scale, torch.cos(angle / 2)], dim=-1)


def quaternion_to_matrix(quat: Tensor) -> Tensor:
    """(..., 4) unit quaternions (x, y, z, w) -> (..., 3, 3) rotation matrices."""
    x, y, z, w = quat.unbind(-1)
    x2, y2, z2, w2 = x * x, y * y, z * z, w * w
    xy, xz, yz, xw, yw, zw = x * y, x * z, y * z, x * w, y * w, z * w
    rows = [x2 - y2 - z2 + w2, 2 * (xy - zw), 2 * (xz + yw),
            2 * (xy + zw), -x2 + y2 - z2 + w2, 2 * (yz - xw),
            2 * (xz - yw), 2 * (yz + xw), -x2 - y2 + z2 + w2]
    return torch.stack(rows, dim=-1).reshape(*quat.shape[:-1], 3, 3)


def matrix_to_quaternion(rotmat: Tensor) -> Tensor:
    """(..., 3, 3) rotation matrices -> (..., 4) unit quaternions (x, y, z, w).

    Shepperd's method: of the four proportional candidates (one per diagonal entry and one
    for the trace) the one with the largest pivot is kept, which is never near zero.
    """
    m = rotmat
    tr = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    d = lambda i, j: m[..., i, j]  # noqa: E731
    candidates = torch.stack([
        torch.stack([1 - tr + 2 * d(0, 0), d(1, 0) + d(0, 1), d(2, 0) + d(0, 2), d(2, 1) - d(1, 2)], -1),
        torch.stack([d(0, 1) + d(1, 0), 1 - tr + 2 * d(1, 1), d(2, 1) + d(1, 2), d(0, 2) - d(2, 0)], -1),
        torch.stack([d(0, 2) + d(2, 0), d(1, 2) + d(2, 1), 1 - tr + 2 * d(2, 2), d(1, 0) - d(0, 1)], -1),
        torch.stack([d(2, 1) - d(1, 2), d(0, 2) - d(2, 0), d(1, 0) - d(0, 1), 1 + tr], -1),
    ], dim=-2)  # (..., 4 candidates, 4)
    pivot = torch.stack([d(0, 0), d(1, 1), d(2, 2), tr], -1).argmax(-1)
    quat = torch.gather(candidates, -2, pivot[..., None, None].expand(*pivot.shape, 1, 4)).squeeze(-2)
    return quat / torch.linalg.vector_norm(quat, dim=-1, keepdim=True)


def quaternion_to_axis_angle(quat: Tensor) -> Tensor:
    """(..., 4) unit quaternions (x, y, z, w) -> (..., 3) axis-angle along the shortest arc
    (angle in [0, pi])."""
    quat = torch.where(quat[..., 3:] < 0, -quat, quat)
    xyz, w = quat[..., :3], quat[..., 3:]
    half = torch.atan2(torch.linalg.vector_norm(xyz, dim=-1, keepdim=True), w)
    angle = 2 * half
    small = angle < _SMALL_ANGLE
    safe = torch.where(small, torch.ones_like(half), half)
    # angle / sin(angle / 2), its Taylor series near 0
    factor = torch.where(small, 2 + angle ** 2 / 12 + 7 * angle ** 4 / 2880, 2 * safe / torch.sin(safe))
    return xyz * factor


def slerp_axis_angle(a: Tensor, b: Tensor, weight: Tensor) -> Tensor:
    """Element-wise spherical interpolation ``a -> b`` along the shortest arc.

    a, b: (..., 3) axis-angle; weight: broadcastable to (...), 0 gives ``a``, 1 gives ``b``.
    Computed as ``R_a exp(w log(R_a^T R_b))``.
    """
    ra, rb = axis_angle_to_matrix(a), axis_angle_to_matrix(b)
    delta = matrix_to_axis_angle(ra.transpose(-1, -2) @ rb)
    step = axis_angle_to_matrix(delta * torch.as_tensor(weight, dtype=a.dtype, device=a.device)[..., None])
    return matrix_to_axis_angle(ra @ step)


def rotation_about_z(angle: Tensor | float, dtype: torch.dtype = torch.float32) -> Tensor:
    """(..., 3, 3) rotation by ``angle`` radians about +z."""
    angle = torch.as_tensor(angle, dtype=dtype)
    c, s = torch.cos(angle), torch.sin(angle)
    zero, one = torch.zeros_like(c), torch.ones_like(c)
    return torch.stack([c, -s, zero, s, c, zero, zero, zero, one], dim=-1).reshape(*angle.shape, 3, 3)


#: SMPL-X rest frame (y up, facing +z) -> project world (z up), body facing +y.
#: Columns: the body's left (+x in SMPL-X) goes to world -x, up to +z, front to +y.
Y_UP_TO_Z_UP_FACING_Y = torch.tensor([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
