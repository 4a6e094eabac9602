"""Scene SDF from an SSO: sign and values on a box, filling of closed shells, rooms stay empty."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ssomotion.errors import ValueRangeError
from ssomotion.model.sdf import SceneSDF
from ssomotion.occupancy import SceneOccupancy
from ssomotion.semantics.vocab import GLOBAL


VOXEL = 0.04


def occupancy(mask: np.ndarray, label: str | np.ndarray = "table") -> SceneOccupancy:
    idx = np.argwhere(mask)
    lab = np.full(len(idx), GLOBAL.id_of(label)) if isinstance(label, str) else label[tuple(idx.T)]
    return SceneOccupancy.from_voxels(idx, np.full((len(idx), 3), 100), lab, VOXEL, np.zeros(3), np.array(mask.shape))


def box_shell(shape=(40, 40, 40), lo=10, hi=30) -> np.ndarray:
    """The surface voxels of the box [lo, hi)^3 (what voxelising its mesh gives)."""
    solid = np.zeros(shape, bool)
    solid[lo:hi, lo:hi, lo:hi] = True
    inner = np.zeros(shape, bool)
    inner[lo + 1 : hi - 1, lo + 1 : hi - 1, lo + 1 : hi - 1] = True
    return solid & ~inner


@pytest.fixture(scope="module")
def box_sdf() -> SceneSDF:
    return SceneSDF.from_occupancy(occupancy(box_shell()))  # box [0.4, 1.2]^3 m


def test_box_sign_and_values(box_sdf):
    centre = box_sdf.query_np(np.array([0.8, 0.8, 0.8]))
    assert centre == pytest.approx(-0.38, abs=1e-6)  # the shell was filled: deep inside
    face = box_sdf.query_np(np.array([0.4, 0.8, 0.8]))
    assert abs(face) < 1e-6  # zero on the box faces
    for d in (0.1, 0.2, 0.3):
        assert box_sdf.query_np(np.array([0.4 - d, 0.8, 0.8])) == pytest.approx(d, abs=1e-5)
        assert box_sdf.query_np(np.array([0.8, 0.8, 1.2 + d])) == pytest.approx(d, abs=1e-5)
    inside = box_sdf.query_np(np.array([[0.5, 0.8, 0.8], [0.8, 0.6, 0.8]]))
    np.testing.assert_allclose(inside, [-0.1, -0.2], atol=1e-5)
    assert box_sdf.query_np(np.array([-5.0, 0.8, 0.8])) > 0  # far outside: positive (border)


def test_query_is_differentiable_and_points_outward(box_sdf):
    p = torch.tensor([[0.45, 0.8, 0.8], [0.8, 0.8, 1.1]], requires_grad=True)
    d = box_sdf.query(p)
    assert d.shape == (2,) and (d < 0).all()
    (g,) = torch.autograd.grad(d.sum(), p)
    torch.testing.assert_close(g[0], torch.tensor([-1.0, 0.0, 0.0]), atol=1e-4, rtol=0)  # towards the nearest face
    torch.testing.assert_close(g[1], torch.tensor([0.0, 0.0, 1.0]), atol=1e-4, rtol=0)
    assert box_sdf.query(torch.zeros(4, 5, 3)).shape == (4, 5)


def test_without_filling_the_shell_interior_is_outside():
    sdf = SceneSDF.from_occupancy(occupancy(box_shell()), fill_cavities=False)
    assert sdf.query_np(np.array([0.8, 0.8, 0.8])) > 0.3
    assert sdf.query_np(np.array([0.42, 0.8, 0.8])) < 0  # in the shell wall


def test_a_closed_room_keeps_its_air():
    shape = (40, 40, 30)
    labels = np.zeros(shape, np.int64)
    labels[:, :, 0] = GLOBAL.id_of("floor")
    labels[:, :, -1] = GLOBAL.id_of("ceiling")
    labels[0, :, 1:-1] = labels[-1, :, 1:-1] = labels[:, 0, 1:-1] = labels[:, -1, 1:-1] = GLOBAL.id_of("wall")
    chair = box_shell(shape, 15, 22)
    labels[chair] = GLOBAL.id_of("chair")
    sdf = SceneSDF.from_occupancy(occupancy(labels > 0, labels))
    assert sdf.query_np(np.array([0.4, 0.4, 0.6])) > 0.2  # the room's air is not filled
    assert sdf.query_np(np.array([0.74, 0.74, 0.74])) < 0  # the chair is solid
    assert sdf.query_np(np.array([0.8, 0.8, 0.02])) < 0  # the floor slab


def test_near_surface_depth_is_the_full_querys_as_points_move(box_sdf):
    """Points walked into the box and out again in steps: every call's depths and gradients
    are those of the full query, and the mask is found again only when a point has moved
    farther than the margin allows."""
    from ssomotion.model.sdf import NearSurface

    rng = np.random.default_rng(0)
    start = torch.as_tensor(rng.uniform(-0.2, 1.8, size=(30, 40, 3)), dtype=torch.float32)
    direction = torch.as_tensor(rng.normal(size=(30, 40, 3)), dtype=torch.float32)
    near = NearSurface(box_sdf, tol=0.01, margin=0.2)
    for k in range(40):
        pts = (start + 0.02 * k * direction).requires_grad_(True)
        got = near.depth(pts)
        (g_got,) = torch.autograd.grad(got.pow(2).sum(), pts)
        pts2 = pts.detach().requires_grad_(True)
        want = torch.relu(-box_sdf.query(pts2) - 0.01)
        (g_want,) = torch.autograd.grad(want.pow(2).sum(), pts2)
        torch.testing.assert_close(got, want, atol=0, rtol=0)
        torch.testing.assert_close(g_got, g_want, atol=1e-7, rtol=0)
    assert (want > 0).any() and (want == 0).any()  # some points inside, some out
    assert 1 < near.checks < 40  # found again as the points moved, not at every call
    with pytest.raises(ValueRangeError, match="margin"):
        NearSurface(box_sdf, margin=0.0)
