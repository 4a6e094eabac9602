"""The plain-torch rotation conversions (ssomotion.body.rotations) against roma and scipy."""

from __future__ import annotations

import math

import numpy as np
import pytest
import roma
import torch
from scipy.spatial.transform import Rotation

from ssomotion.body import rotations as rot


def _rotvecs(n: int = 400, seed: int = 0) -> torch.Tensor:
    """Random axis-angles with angles spread over [0, pi], plus the hard ones: zero, tiny,
    exactly pi, just below pi (float64)."""
    g = torch.Generator().manual_seed(seed)
    axis = torch.nn.functional.normalize(torch.randn(n, 3, generator=g, dtype=torch.float64), dim=-1)
    angle = torch.rand(n, 1, generator=g, dtype=torch.float64) * math.pi
    angle[:8] = torch.tensor([0.0, 1e-9, 1e-5, 5e-4, 2e-3, math.pi, math.pi - 1e-7, math.pi - 1e-3],
                             dtype=torch.float64)[:, None]
    return axis * angle


def test_axis_angle_to_matrix_matches_roma_and_scipy():
    v = _rotvecs()
    ours = rot.axis_angle_to_matrix(v)
    torch.testing.assert_close(ours, roma.rotvec_to_rotmat(v), atol=1e-12, rtol=0)
    np.testing.assert_allclose(ours.numpy(), Rotation.from_rotvec(v.numpy()).as_matrix(), atol=1e-12)


def test_matrix_to_axis_angle_round_trips_and_matches_roma():
    v = _rotvecs(seed=1)
    m = rot.axis_angle_to_matrix(v)
    back = rot.matrix_to_axis_angle(m)
    torch.testing.assert_close(rot.axis_angle_to_matrix(back), m, atol=1e-12, rtol=0)
    ok = v.norm(dim=-1) < math.pi - 1e-3  # at pi, v and -v are the same rotation
    torch.testing.assert_close(back[ok], v[ok], atol=1e-9, rtol=0)
    torch.testing.assert_close(back[ok], roma.rotmat_to_rotvec(m)[ok], atol=1e-9, rtol=0)
    assert float(back.norm(dim=-1).max()) <= math.pi + 1e-9


def test_quaternions_match_roma_in_xyzw_order():
    v = _rotvecs(seed=2)
    q = rot.axis_angle_to_quaternion(v)
    torch.testing.assert_close(q, roma.rotvec_to_unitquat(v), atol=1e-12, rtol=0)
    torch.testing.assert_close(rot.quaternion_to_matrix(q), roma.unitquat_to_rotmat(q), atol=1e-12, rtol=0)
    q2 = rot.matrix_to_quaternion(rot.quaternion_to_matrix(q))
    torch.testing.assert_close(q2 * torch.sign(q2[..., 3:] + 1e-30), q * torch.sign(q[..., 3:] + 1e-30),
                               atol=1e-9, rtol=0)


def test_sixd_to_matrix_matches_roma_gram_schmidt():
    g = torch.Generator().manual_seed(3)
    sixd = torch.randn(200, 6, generator=g, dtype=torch.float64)
    ours = rot.sixd_to_matrix(sixd)
    cols = sixd.reshape(-1, 2, 3).transpose(-1, -2)
    torch.testing.assert_close(ours, roma.special_gramschmidt(cols), atol=1e-12, rtol=0)
    torch.testing.assert_close(torch.linalg.det(ours), torch.ones(200, dtype=torch.float64))


@pytest.mark.parametrize("angle", [0.0, 1e-6, 0.5, math.pi - 1e-4])
def test_gradients_are_finite_and_right_at_small_and_large_angles(angle):
    v = (torch.tensor([[0.3, -0.5, 0.8]], dtype=torch.float64).div(math.sqrt(0.98)) * angle).requires_grad_()
    f = lambda x: rot.matrix_to_axis_angle(rot.axis_angle_to_matrix(x) @ rot.axis_angle_to_matrix(x * 0.5))  # noqa: E731
    g, = torch.autograd.grad(f(v).sum(), v)
    assert torch.isfinite(g).all()
    if angle < 1:  # away from the pi wrap, the composed map is 1.5 x, so its gradient is 1.5 per axis
        torch.testing.assert_close(g, torch.full_like(v, 1.5), atol=1e-6, rtol=0)


def test_float32_batched_shapes():
    v = _rotvecs(24, seed=4).float().reshape(2, 3, 4, 3)
    m = rot.axis_angle_to_matrix(v)
    assert m.shape == (2, 3, 4, 3, 3) and m.dtype == torch.float32
    assert rot.matrix_to_axis_angle(m).shape == (2, 3, 4, 3)
    assert rot.axis_angle_to_quaternion(v).shape == (2, 3, 4, 4)
