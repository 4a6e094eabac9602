"""Rotation conversions (torch, batched over leading dims, differentiable), built on roma.

Conventions: axis-angle = rotation vector (axis * angle, radians); rotation matrices act on
column vectors (``p' = R @ p``); the 6D representation (Zhou et al. 2019) is the first two
**columns** of the matrix, ``(R[:, 0], R[:, 1])`` flattened to 6 numbers, mapped back by
Gram-Schmidt.
"""

from __future__ import annotations

import roma
import torch
from torch import Tensor


def axis_angle_to_matrix(rotvec: Tensor) -> Tensor:
    """(..., 3) axis-angle -> (..., 3, 3) rotation matrices."""
    return roma.rotvec_to_rotmat(rotvec)


def matrix_to_axis_angle(rotmat: Tensor) -> Tensor:
    """(..., 3, 3) rotation matrices -> (..., 3) axis-angle, angle in [0, pi]."""
    return roma.rotmat_to_rotvec(rotmat)


def matrix_to_6d(rotmat: Tensor) -> Tensor:
    """(..., 3, 3) -> (..., 6): the first two columns, column after column."""
    return rotmat[..., :, :2].transpose(-1, -2).reshape(*rotmat.shape[:-2], 6)


def sixd_to_matrix(sixd: Tensor) -> Tensor:
    """(..., 6) -> (..., 3, 3) by Gram-Schmidt on the two columns (any 6 numbers whose
    halves are not parallel give a rotation)."""
    cols = sixd.reshape(*sixd.shape[:-1], 2, 3).transpose(-1, -2)
    return roma.special_gramschmidt(cols)


def axis_angle_to_6d(rotvec: Tensor) -> Tensor:
    """(..., 3) -> (..., 6)."""
    return matrix_to_6d(axis_angle_to_matrix(rotvec))


def sixd_to_axis_angle(sixd: Tensor) -> Tensor:
    """(..., 6) -> (..., 3)."""
    return matrix_to_axis_angle(sixd_to_matrix(sixd))


def axis_angle_to_quaternion(rotvec: Tensor) -> Tensor:
    """(..., 3) -> (..., 4) unit quaternions, roma's (x, y, z, w) order."""
    return roma.rotvec_to_unitquat(rotvec)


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
