"""Posture figures of posed joints, differentiable (torch): the one definition that the
whole-motion gates (:mod:`ssomotion.evaluation.whole_motion`, numpy in, degrees out), the
interaction refinement (:mod:`ssomotion.synthesis.refine`) and the foot lock share.

The body's facing is horizontal and perpendicular to its hips: ``(left hip - right hip) x z``.
"""

from __future__ import annotations

import torch
from torch import Tensor

from ssomotion.body.skeleton import LEFT_HIP, NECK, PELVIS, RIGHT_HIP


def facing(joints: Tensor) -> Tensor:
    """``(..., 2)`` unit horizontal facing of joints ``(..., J, 3)`` (world, z up)."""
    across = joints[..., LEFT_HIP, :2] - joints[..., RIGHT_HIP, :2]
    ahead = torch.stack([across[..., 1], -across[..., 0]], dim=-1)
    return ahead / ahead.norm(dim=-1, keepdim=True).clamp_min(1e-9)


def lean_back(joints: Tensor) -> Tensor:
    """``(...,)`` radians the trunk (pelvis -> neck) of joints ``(..., J, 3)`` (world, z up)
    leans back from the vertical, in the vertical plane of the body's :func:`facing`;
    negative: forward."""
    trunk = joints[..., NECK, :] - joints[..., PELVIS, :]
    ahead = (trunk[..., :2] * facing(joints)).sum(-1)
    return torch.atan2(-ahead, trunk[..., 2])


__all__ = ["facing", "lean_back"]
