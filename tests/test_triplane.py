"""Body frame, sensor grid and the six tri-plane maps; dense reference == fast path."""

from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from occ_helpers import random_occupancy, wall_occupancy
from ssomotion.occupancy import (
    DEFAULT_GRID, MODEL_PLANES, PLANES, BodyFrame, SceneOccupancy, sensor_points, triplane_dense, triplane_fast,
)
from ssomotion.semantics.vocab import GLOBAL

WALL = GLOBAL.id_of("wall")
SHAPES = {"neg_x": (81, 101), "pos_x": (81, 101), "neg_y": (81, 101), "pos_y": (81, 101), "down": (101, 101), "up": (101, 101)}


def test_grid_defaults_are_the_papers():
    g = DEFAULT_GRID
    assert g.shape == (101, 101, 81) and g.num_sensors == 826_281
    assert g.half_extent == pytest.approx((2.0, 2.0, 1.6))
    assert g.down_start == 50 and g.empty_depth * g.spacing == pytest.approx(2.04)
    assert MODEL_PLANES == ("neg_x", "pos_x", "neg_y", "pos_y", "down")


@pytest.mark.parametrize("deg,forward", [(0, (0, 1)), (90, (-1, 0)), (180, (0, -1)), (-90, (1, 0))])
def test_heading_convention(deg, forward):
    f = BodyFrame.from_heading_deg([1, 2, 0.9], deg)
    np.testing.assert_allclose(f.rotation[:2, 1], forward, atol=1e-12)  # body +y in world
    np.testing.assert_allclose(np.cross(f.rotation[:, 2], f.rotation[:, 0]), f.rotation[:, 1], atol=1e-12)
    np.testing.assert_allclose(f.to_local(f.to_world([[0.3, -0.2, 0.5]])), [[0.3, -0.2, 0.5]], atol=1e-12)


def test_frame_from_joints():
    joints = np.zeros((22, 3))
    joints[0] = [1.0, 1.0, 0.9]
    joints[1] = [1.0, 1.1, 0.85]  # left hip at +y  -> right hip at -y -> body x = world -y
    joints[2] = [1.0, 0.9, 0.85]
    f = BodyFrame.from_joints(joints)
    assert f.heading_deg == pytest.approx(-90)  # facing world +x
    np.testing.assert_allclose(f.pelvis, joints[0])


def test_sensor_points_span_the_box():
    f = BodyFrame.from_heading_deg([0, 0, 1], 0)
    p = sensor_points(f)
    assert p.shape == (101, 101, 81, 3)
    np.testing.assert_allclose(p[0, 0, 0], [-2, -2, -0.6])
    np.testing.assert_allclose(p[-1, -1, -1], [2, 2, 2.6])


def test_shapes_dtypes_and_empty_scene_far_away():
    occ = random_occupancy(np.random.default_rng(0))
    far = BodyFrame.from_heading_deg([100.0, -50.0, 3.0], 33)
    for fn in (triplane_dense, triplane_fast):
        maps = fn(occ, far)
        for p in PLANES:
            m = maps[p]
            assert m.depth.shape == SHAPES[p] and m.depth.dtype == np.float32
            assert m.rgb.shape == SHAPES[p] + (3,) and m.rgb.dtype == np.uint8
            assert m.label.shape == SHAPES[p]
            assert (m.depth == np.float32(51 * 0.04)).all() and not m.label.any() and not m.rgb.any()


@pytest.mark.parametrize("method", [triplane_dense, triplane_fast])
def test_wall_in_front_is_seen_at_its_distance(method):
    occ = wall_occupancy(iy=50, grid=(120, 100, 100))  # wall voxels cover y in [2.00, 2.04)
    # pelvis at the centre of voxel iy=25 (y = 1.02): sensor j hits voxel 25 + (j - 50), the wall at j = 75
    f = BodyFrame.from_heading_deg([2.02, 1.02, 1.62], 0)
    maps = method(occ, f)
    front = maps["pos_y"]
    assert np.allclose(front.depth, 1.0) and (front.label == WALL).all()
    assert (front.rgb == [200, 10, 10]).all()
    assert (maps["neg_y"].depth == np.float32(2.04)).all()  # nothing behind
    # turning left by 90 degrees puts the wall on the body's right
    right = method(occ, BodyFrame.from_heading_deg([2.02, 1.02, 1.62], 90))
    assert np.allclose(right["pos_x"].depth, 1.0) and (right["neg_x"].depth == np.float32(2.04)).all()
    behind = method(occ, BodyFrame.from_heading_deg([2.02, 1.02, 1.62], 180))
    assert np.allclose(behind["neg_y"].depth, 1.0)


@pytest.mark.parametrize("method", [triplane_dense, triplane_fast])
def test_image_orientation(method):
    """Row 0 is the top of the side maps and the front of the top-down map."""
    grid = np.array([100, 100, 60])
    # a floor slab at iz = 0 (z in [0, 0.04)) and a block in front of the body (y > pelvis)
    i, j = np.meshgrid(np.arange(100), np.arange(100), indexing="ij")
    floor = np.stack([i.ravel(), j.ravel(), np.zeros(i.size, int)], 1)
    block = np.array([[x, y, z] for x in range(45, 55) for y in range(70, 75) for z in range(0, 5)])
    idx = np.unique(np.concatenate([floor, block]), axis=0)
    lab = np.where((idx[:, 1] >= 70) & (idx[:, 1] < 75) & (idx[:, 0] >= 45) & (idx[:, 0] < 55), GLOBAL.id_of("chair"), GLOBAL.id_of("floor"))
    occ = SceneOccupancy.from_voxels(idx, np.full((len(idx), 3), 90), lab, 0.04, np.zeros(3), grid)
    f = BodyFrame.from_heading_deg([2.0, 2.0, 0.94], 0)  # pelvis 0.92 m above the floor top
    maps = method(occ, f)
    side = maps["neg_x"].label
    floor_rows = np.nonzero((side == GLOBAL.id_of("floor")).any(1))[0]
    assert floor_rows.min() > 60  # the floor is at the bottom of the image
    top = maps["down"].label
    chair_rows = np.nonzero((top == GLOBAL.id_of("chair")).any(1))[0]
    assert chair_rows.max() < 50  # the block in front appears in the upper half
    # the down map starts 0.4 m above the pelvis: the floor is (0.94 + 0.4 - 0.04) / 0.04 steps down
    d = maps["down"].depth[90, 10]
    assert d == pytest.approx(round((0.94 + 0.40 - 0.02) / 0.04) * 0.04, abs=1e-6)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(0, 6000),
    px=st.floats(-4.0, 7.0), py=st.floats(-4.0, 6.0), pz=st.floats(-2.0, 4.0),
    heading=st.floats(-720.0, 720.0),
    voxel=st.sampled_from([0.04, 0.04, 0.05, 0.03]),
)
@pytest.mark.slow
def test_dense_equals_fast(seed, n, px, py, pz, heading, voxel):
    occ = random_occupancy(np.random.default_rng(seed), n=n, voxel=voxel)
    f = BodyFrame.from_heading_deg([px, py, pz], heading)
    assert triplane_dense(occ, f).equals(triplane_fast(occ, f))


@pytest.mark.parametrize("heading", [0.0, 90.0, 180.0, 45.0])
def test_dense_equals_fast_on_voxel_aligned_poses(heading):
    """Poses exactly on voxel faces (where floor rounding is most fragile)."""
    occ = random_occupancy(np.random.default_rng(7), n=20000)
    for p in ([0.0, 0.5, 0.4], [0.04, 0.08, 0.12], [1.0, 1.0, 1.0]):
        f = BodyFrame.from_heading_deg(p, heading)
        assert triplane_dense(occ, f).equals(triplane_fast(occ, f))


def test_up_map_is_the_ceiling_view():
    idx = np.array([[x, y, 70] for x in range(100) for y in range(100)])  # ceiling slab at iz=70
    ceil = SceneOccupancy.from_voxels(idx, np.full((len(idx), 3), 7), np.full(len(idx), GLOBAL.id_of("ceiling")),
                                      0.04, np.zeros(3), np.array([100, 100, 80]))
    f = BodyFrame.from_heading_deg([2.02, 2.02, 2.02], 10)  # pelvis in voxel iz=50
    maps = triplane_fast(ceil, f)
    centre = (slice(15, 86), slice(15, 86))  # the rotated grid's corners reach past the 4 m slab
    assert np.allclose(maps["up"].depth[centre], 20 * 0.04)
    assert (maps["up"].label[centre] == GLOBAL.id_of("ceiling")).all()
    assert (maps["down"].depth == np.float32(2.04)).all()  # the down map starts below the ceiling


# --------------------------------------------------------------------------- the compiled kernels
def _fast_with(monkeypatch, kernels_of, occ, frame):
    from ssomotion.occupancy import kernels

    monkeypatch.setattr(kernels, "compiled", lambda how=None: kernels_of)
    return triplane_fast(occ, frame)


def test_ahead_of_time_and_jit_kernels_agree(monkeypatch):
    """`make setup` builds the kernels ahead of time; the JIT build of the same source gives
    the same maps (and both the dense reference's), at poses in and outside the scene and at
    another voxel size (a voxel layer with two sensor layers)."""
    from ssomotion.occupancy import build_kernels, kernels

    if not build_kernels.built():
        if os.environ.get("CI"):
            pytest.fail("the ahead-of-time tri-plane kernels are not built (make setup builds them)")
        pytest.skip("the ahead-of-time tri-plane kernels are not built (make setup builds them)")
    aot, jit = kernels.compiled("aot"), kernels.compiled("jit")
    assert aot[0] is not jit[0] and type(aot[0]).__module__ != type(jit[0]).__module__
    rng = np.random.default_rng(3)
    for voxel in (0.04, 0.03):
        occ = random_occupancy(rng, n=8000, voxel=voxel)
        for p, h in (([1.0, 1.2, 0.9], 30.0), ([-3.0, 0.5, 0.5], -100.0), ([0.04, 0.08, 0.12], 90.0)):
            f = BodyFrame.from_heading_deg(p, h)
            a, j = _fast_with(monkeypatch, aot, occ, f), _fast_with(monkeypatch, jit, occ, f)
            assert a.equals(j) and a.equals(triplane_dense(occ, f))


def test_kernels_of_another_source_are_not_used(tmp_path, monkeypatch):
    """An ahead-of-time build whose digest is not the current kernels.py's is refused (the JIT
    kernels are used), and SSOMOTION_JIT_KERNELS=1 asks for the JIT ones."""
    from ssomotion.occupancy import kernels

    digest = tmp_path / "_kernels_aot.digest"
    digest.write_text("0123456789abcdef\n")
    monkeypatch.setattr(kernels, "aot_paths", lambda: (tmp_path, digest))
    monkeypatch.setattr(kernels, "_loaded", {})
    assert kernels._ahead_of_time() is None
    with pytest.raises(ImportError, match="not built for this kernels.py"):
        kernels.compiled("aot")
    monkeypatch.setenv(kernels.ENV_JIT, "1")
    march, _ = kernels.compiled()
    assert march is kernels.compiled("jit")[0]
    with pytest.raises(ValueError):
        kernels.compiled("gpu")
