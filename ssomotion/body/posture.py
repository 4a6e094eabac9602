"""Posture figures of posed joints, differentiable (torch): the one definition that the
whole-motion gates (:mod:`ssomotion.evaluation.whole_motion`, numpy in, degrees out) and the
interaction refinement's lean term (:mod:`ssomotion.synthesis.refine`) share."""

from __future__ import annotations

import torch
from torch import Tensor

from ssomotion.body.skeleton import LEFT_HIP, NECK, PELVIS, RIGHT_HIP


def lean_back(joints: Tensor) -> Tensor:
    """``(...,)`` radians the trunk (pelvis -> neck) of joints ``(..., J, 3)`` (world, z up)
    leans back from the vertical, in the vertical plane of the body's facing (horizontal,
    perpendicular to the hips: ``(left hip - right hip) x z``); negative: forward."""
    trunk = joints[..., NECK, :] - joints[..., PELVIS, :]
    across = joints[..., LEFT_HIP, :2] - joints[..., RIGHT_HIP, :2]
    ahead = (trunk[..., 0] * across[..., 1] - trunk[..., 1] * across[..., 0]) / across.norm(dim=-1).clamp_min(1e-9)
    return torch.atan2(-ahead, trunk[..., 2])


__all__ = ["lean_back"]
