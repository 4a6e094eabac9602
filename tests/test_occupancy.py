"""Voxelisation, SSO storage and the official compact_occ format."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings, strategies as st
from scipy import ndimage

from occ_helpers import mesh_scene, random_occupancy
from ssomotion.errors import InputFileError, ValueRangeError
from ssomotion.occupancy import SceneOccupancy, load_occupancy, read_compact_occ, voxelize, write_compact_occ
from ssomotion.occupancy.sso import load_npz
from ssomotion.scene import Scene
from ssomotion.semantics.vocab import GLOBAL, MPCAT40, to_global


def _background_components(occ: SceneOccupancy) -> int:
    """Number of 6-connected components of empty space in the padded grid."""
    occupied = np.pad(occ.occupied_mask(), 2)
    _, n = ndimage.label(~occupied)  # default structure = 6-connectivity
    return n


@pytest.mark.parametrize("yaw,tilt", [(0.0, 0.0), (0.5, 0.0), (0.3, 0.4), (1.1, 0.9)])
def test_closed_box_gives_closed_shell(yaw, tilt):
    box = trimesh.creation.box((1.3, 0.9, 0.7))  # 12 large triangles: sampling must fill them
    box.apply_transform(trimesh.transformations.euler_matrix(tilt, 0.2 * tilt, yaw))
    box.apply_translation((2.0, 1.0, 0.8))
    occ = voxelize(mesh_scene(box))
    assert _background_components(occ) == 2, "the voxel shell of a closed box leaks"
    # the shell is thin: no voxel farther than one voxel diagonal from the surface
    dist = np.abs(trimesh.proximity.signed_distance(box, occ.centers()[::50]))
    assert dist.max() <= np.sqrt(3) * 0.04 / 2 + 1e-9


def test_open_box_is_open():
    box = trimesh.creation.box((1.0, 1.0, 1.0))
    box.update_faces(np.arange(len(box.faces)) >= 2)  # remove one face (two triangles)
    occ = voxelize(mesh_scene(box))
    assert _background_components(occ) == 1


def test_colour_mean_and_majority_label():
    # two small triangles inside voxel (0,0,0) (tiny, so only their corners are sampled):
    # 4 samples labelled chair, 2 labelled sofa; colours 0 and 90 -> mean 30.
    v = np.array([[0.005, 0.005, 0.005], [0.01, 0.005, 0.005], [0.005, 0.01, 0.005],
                  [0.015, 0.015, 0.015], [0.02, 0.015, 0.015], [0.015, 0.02, 0.015]])
    f = np.array([[0, 1, 2], [3, 4, 5]])
    chair, sofa = GLOBAL.id_of("chair"), GLOBAL.id_of("sofa")
    labels = np.array([chair, chair, chair, chair, sofa, sofa], np.int32)
    colors = np.array([[0] * 3, [0] * 3, [0] * 3, [0] * 3, [90] * 3, [90] * 3], np.uint8)
    occ = voxelize(Scene("two", v, f, colors, labels=labels))
    assert len(occ) == 1
    assert occ.label[0] == chair
    assert occ.rgb[0].tolist() == [30, 30, 30]


def test_void_dropped_unknown_kept():
    box = trimesh.creation.box((1, 1, 1))
    occ_void = voxelize(mesh_scene(box, label="void"))
    occ_unknown = voxelize(mesh_scene(box, label="unknown"))
    assert len(occ_void) == 0
    assert len(occ_unknown) > 0 and (occ_unknown.label == GLOBAL.unknown_id).all()


def test_face_labels_and_bounds_convention():
    box = trimesh.creation.box((0.8, 0.8, 0.8))
    fl = np.where(np.arange(len(box.faces)) < 6, GLOBAL.id_of("table"), GLOBAL.id_of("bed")).astype(np.int32)
    sc = Scene("fl", box.vertices, box.faces, np.full((8, 3), 50, np.uint8), face_labels=fl)
    occ = voxelize(sc)
    assert set(np.unique(occ.label)) == {GLOBAL.id_of("table"), GLOBAL.id_of("bed")}
    np.testing.assert_allclose(occ.min_bound, box.vertices.min(0) - 0.02)
    assert (occ.grid_size == np.ceil((0.8 + 0.04) / 0.04)).all()


def test_lookup_matches_dense_grid():
    occ = random_occupancy(np.random.default_rng(0))
    lab, _ = occ.dense()
    rng = np.random.default_rng(1)
    q = rng.integers(-3, occ.grid_size + 3, (5000, 3))
    rows = occ.lookup(q)
    inside = ((q >= 0) & (q < occ.grid_size)).all(1)
    expect = np.zeros(len(q), np.int32)
    expect[inside] = lab[tuple(q[inside].T)]
    got = np.where(rows >= 0, occ.label[np.maximum(rows, 0)], 0)
    np.testing.assert_array_equal(got, expect)


def test_npz_round_trip(tmp_path):
    occ = random_occupancy(np.random.default_rng(2))
    back = load_npz(occ.save(tmp_path / "occ.npz"))
    for k in ("index", "rgb", "label", "min_bound", "grid_size"):
        np.testing.assert_array_equal(getattr(back, k), getattr(occ, k))
    assert back.voxel_size == occ.voxel_size


def _official_fixture(tmp_path, rng, n=500):
    grid = [40, 30, 20]
    keys = rng.choice(np.prod(grid), n, replace=False)
    idx = np.stack(np.unravel_index(keys, grid), 1)
    rows = np.concatenate([idx, rng.integers(0, 256, (n, 3)), np.full((n, 1), 255), rng.integers(1, 42, (n, 1))], 1).astype(np.int32)
    d = tmp_path / "MPH16"
    d.mkdir()
    np.save(d / "compact_occ.npy", rows)
    lo = [-1.2345678901, 0.11, -0.02]
    info = {"voxel_size": 0.04, "grid_size": grid, "min_bound": lo, "max_bound": [l + g * 0.04 for l, g in zip(lo, grid)]}
    (d / "compact_occ_info.json").write_text(json.dumps(info, indent=4))
    return d, rows, info


def test_official_round_trip_exact(tmp_path):
    d, rows, info = _official_fixture(tmp_path, np.random.default_rng(3))
    occ = read_compact_occ(d / "compact_occ.npy", MPCAT40)
    # labels are global ids now
    assert set(np.unique(occ.label)) <= set(to_global(MPCAT40)[1:].tolist())
    out = tmp_path / "out" / "compact_occ.npy"
    npy, info_file = write_compact_occ(occ, out)
    back = np.load(npy)
    assert back.dtype == np.int32
    np.testing.assert_array_equal(back, rows)
    assert json.loads(info_file.read_text()) == info
    assert (d / "compact_occ.npy").read_bytes() == npy.read_bytes()


def test_official_reader_via_load_occupancy_directory(tmp_path):
    d, rows, _ = _official_fixture(tmp_path, np.random.default_rng(4))
    occ = load_occupancy(d, "mpcat40")
    assert len(occ) == len(rows)


def test_voxelised_scene_to_official_and_back(tmp_path):
    box = trimesh.creation.box((1, 1, 1))
    occ = voxelize(mesh_scene(box, label="chair"))
    npy, _ = write_compact_occ(occ, tmp_path / "compact_occ.npy", MPCAT40)
    back = read_compact_occ(npy, MPCAT40)
    np.testing.assert_array_equal(back.index, occ.index)
    np.testing.assert_array_equal(back.label, occ.label)
    with pytest.raises(ValueRangeError, match="cannot write labels"):
        write_compact_occ(voxelize(mesh_scene(box, label="unknown")), tmp_path / "x" / "compact_occ.npy", MPCAT40)
    assert not (tmp_path / "x" / "compact_occ.npy").exists()


@pytest.mark.parametrize("corrupt,match", [
    (lambda d: (d / "compact_occ_info.json").unlink(), "missing"),
    (lambda d: (d / "compact_occ_info.json").write_text("{not json"), "not valid JSON"),
    (lambda d: (d / "compact_occ_info.json").write_text(json.dumps({"voxel_size": 0.04})), "missing keys"),
    (lambda d: _edit_info(d, grid_size=[10, 10, 10], max_bound=None), "outside grid_size"),
    (lambda d: _edit_info(d, max_bound=[9, 9, 9]), "max_bound"),
    (lambda d: np.save(d / "compact_occ.npy", np.zeros((3, 7), np.int32)), "shape"),
    (lambda d: np.save(d / "compact_occ.npy", _rows_with_label(d, 77)), "mpcat40 ids"),
    (lambda d: np.save(d / "compact_occ.npy", _rows_with_label(d, 0)), "void"),
    (lambda d: (d / "compact_occ.npy").write_bytes(b"\x93NUMPY garbage"), "unreadable"),
])
def test_official_bad_input(tmp_path, corrupt, match):
    d, _, _ = _official_fixture(tmp_path, np.random.default_rng(5))
    corrupt(d)
    with pytest.raises(InputFileError, match=match) as e:
        read_compact_occ(d / "compact_occ.npy", MPCAT40)
    assert "\n" not in str(e.value)


def _edit_info(d, **kw):
    info = json.loads((d / "compact_occ_info.json").read_text())
    for k, v in kw.items():
        if v is None:
            info[k] = [l + g * info["voxel_size"] for l, g in zip(info["min_bound"], info["grid_size"])]
        else:
            info[k] = v
    (d / "compact_occ_info.json").write_text(json.dumps(info))


def _rows_with_label(d, label):
    rows = np.load(d / "compact_occ.npy")
    rows[0, 7] = label
    return rows


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(0.02, 0.08))
def test_voxel_indices_follow_floor_convention(seed, voxel):
    """Every occupied voxel contains a point of the surface it came from."""
    rng = np.random.default_rng(seed)
    m = trimesh.creation.icosphere(subdivisions=1, radius=rng.uniform(0.2, 0.6))
    m.apply_translation(rng.uniform(-2, 2, 3))
    occ = voxelize(mesh_scene(m), voxel=voxel)
    # voxel centres lie within half a voxel diagonal of the surface
    d = np.abs(trimesh.proximity.signed_distance(m, occ.centers()[:200]))
    assert d.max() <= np.sqrt(3) * voxel / 2 + 1e-9
    # and every vertex's voxel is occupied
    assert (occ.lookup(occ.voxel_of(m.vertices)) >= 0).all()


def test_the_package_voxelize_is_the_function_even_after_its_module_is_imported():
    import importlib

    importlib.import_module("ssomotion.occupancy.voxelizer")
    from ssomotion.occupancy import voxelize

    assert callable(voxelize) and voxelize.__module__ == "ssomotion.occupancy.voxelizer"
