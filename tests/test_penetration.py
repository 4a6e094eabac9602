"""The penetration measure (ssomotion.penetration): the readings the penetration issue
requires, in the demo room, in a PROX-layout mesh with open, duplicated and
self-intersecting faces loaded from a file, in an SSO-only scene, and with no floor."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from fixtures_scenes import rgb_props, write_binary_ply, xyz_props
from ssomotion.body.model import default_body_model
from ssomotion.body.poses import named_pose, upright_orient
from ssomotion.occupancy.voxelizer import voxelize
from ssomotion.penetration import NO_FLOOR_NOTE, PenetrationMeasure, body_poser, find_floor, motion_penetration
from ssomotion.scene.loaders import load_scene
from ssomotion.scene.rooms import DEMO_STAND_POSE, demo_room

TOL = 0.01


@pytest.fixture(scope="module")
def body():
    return default_body_model()


@pytest.fixture(scope="module")
def demo():
    scene = demo_room()
    occ = voxelize(scene)
    return scene, occ, PenetrationMeasure.of_scene(occ, scene)


def standing(body, x: float, y: float, floor: float = 0.0, heading_deg: float = 0.0) -> np.ndarray:
    """(69,) a standing body at (x, y), lowest vertex on ``floor``."""
    p = named_pose("stand", body)
    p[:3] = upright_orient(np.radians(heading_deg))
    with torch.no_grad():
        out = body(torch.as_tensor(p)[None])
    p[66:] += np.array([x - out.joints[0, 0, 0].item(), y - out.joints[0, 0, 1].item(),
                        floor - out.vertices[0, :, 2].min().item()], np.float32)
    return p


def verts_of(body, params: np.ndarray) -> np.ndarray:
    with torch.no_grad():
        return body(torch.as_tensor(params[None])).vertices[0].numpy().astype(np.float64)


def hand_vertices(body, params: np.ndarray) -> np.ndarray:
    """The right hand's vertices (those within 10 cm of the right wrist, SMPL-X joint 21)."""
    with torch.no_grad():
        out = body(torch.as_tensor(params[None]))
    v, wrist = out.vertices[0].numpy().astype(np.float64), out.joints[0, 21].numpy()
    return v[np.linalg.norm(v - wrist, axis=1) < 0.10]


# --------------------------------------------------------------------------- demo room
@pytest.mark.slow
def test_demo_floor_is_the_mesh_floor(demo):
    _, occ, m = demo
    assert m.floor.height == pytest.approx(0.0, abs=1e-6) and m.floor.source == "floor faces"
    assert m.kind == "mesh distance" and m.note == ""


def test_standing_and_walking_bodies_read_clean(demo, body):
    _, _, m = demo
    x, y, _ = DEMO_STAND_POSE
    frames = np.stack([standing(body, x + 0.05 * k, y, 0.0, 10 * k) for k in range(6)])
    prof = motion_penetration(frames, body_poser(body), m)
    assert prof.penetrating_frames == 0, prof.describe()
    assert prof.floor.max_depth <= TOL and prof.objects.max_depth <= TOL
    assert prof.worst == -1 and "clean" in prof.describe()


def test_body_under_the_floor_reads_its_depth(demo, body):
    _, _, m = demo
    x, y, _ = DEMO_STAND_POSE
    frames = np.stack([standing(body, x, y, 0.0), standing(body, x, y, -0.30)])
    prof = motion_penetration(frames, body_poser(body), m)
    assert prof.floor.count[0] == 0 and prof.floor.count[1] > 100
    assert prof.floor.depth[1] == pytest.approx(0.30, abs=1e-3)
    assert prof.floor.worst == 1 and prof.worst == 1
    assert prof.objects.count[1] == 0, "the floor is not furniture"
    assert "30.0 cm" in prof.floor.describe()


def _sofa(scene):
    sofa = next(o for o in scene.objects if o.category == "sofa")
    seat = next(s for s in sofa.surfaces if s["kind"] == "seat")
    return sofa, seat


def test_hand_five_cm_into_the_sofa_reads_five_cm(demo, body):
    scene, _, m = demo
    sofa, seat = _sofa(scene)
    hand = hand_vertices(body, standing(body, 0.0, 0.0))
    centre = np.asarray(seat["polygon"], float).mean(0)
    # pressed down into the seat cushion from above: its lowest point 5 cm under the seat top
    down = hand + np.array([centre[0], centre[1], seat["height"] - 0.05]) - [*hand[:, :2].mean(0), hand[:, 2].min()]
    d = m.object_depth(down)
    assert d.max() == pytest.approx(0.05, abs=0.01)
    assert m.floor_depth(down).max() == 0.0
    # the same hand resting on the cushion (1 mm above) reads clean
    rest = down + [0, 0, 0.051]
    assert m.object_depth(rest).max() <= TOL


def test_a_sitting_body_on_the_sofa_is_mostly_clean(demo, body):
    """A body seated on the seat, pelvis just above it, reaches the cushion only within
    the tolerance's order (the soft-tissue contact), far from a penetration."""
    scene, _, m = demo
    sofa, seat = _sofa(scene)
    p = named_pose("sit", body)
    front = np.asarray(seat["front"], float)
    p[:3] = upright_orient(float(np.arctan2(front[1], front[0]) - np.pi / 2))
    with torch.no_grad():
        out = body(torch.as_tensor(p)[None])
    centre = np.asarray(seat["polygon"], float).mean(0)
    low_pelvis = out.vertices[0, :, 2].numpy()[np.linalg.norm(out.vertices[0].numpy() - out.joints[0, 0].numpy(), axis=1) < 0.2].min()
    p[66:] += np.array([centre[0] - out.joints[0, 0, 0].item(), centre[1] - out.joints[0, 0, 1].item(),
                        seat["height"] + 0.005 - low_pelvis], np.float32)
    d = m.object_depth(verts_of(body, p))
    assert np.quantile(d, 0.99) <= 0.03


# --------------------------------------------------------------------------- a bad mesh from a file
def _box(lo, hi, drop_bottom: bool = False):
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    v = np.array([[x, y, z] for z in (z0, z1) for y in (y0, y1) for x in (x0, x1)], float)
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    if drop_bottom:
        quads = quads[1:]
    faces = [[a, b, c] for a, b, c, d in quads] + [[a, c, d] for a, b, c, d in quads]
    return v, faces


def write_bad_prox(path, with_floor: bool = True):
    """A PROX ``*_withlabels.ply`` (per-vertex labels in red = mpcat40 id x 5): an open
    single-sided floor quad, a sofa seat box open at the bottom whose top faces are
    duplicated, and a backrest box that cuts through the seat (self-intersecting)."""
    parts = []
    if with_floor:
        parts.append((np.array([[-2, -2, 0], [2, -2, 0], [2, 2, 0], [-2, 2, 0]], float), [[0, 1, 2], [0, 2, 3]], 2 * 5))
    seat_v, seat_f = _box((-0.5, -0.4, 0.0), (0.5, 0.4, 0.45), drop_bottom=True)
    seat_f = seat_f + [f for f in seat_f if all(seat_v[i, 2] == 0.45 for i in f)]  # duplicated top
    parts.append((seat_v, seat_f, 10 * 5))
    back_v, back_f = _box((-0.5, 0.15, 0.2), (0.5, 0.45, 0.9))  # through the seat's back half
    parts.append((back_v, back_f, 10 * 5))
    verts, faces, red, off = [], [], [], 0
    for v, f, r in parts:
        verts.append(v)
        faces += [[i + off for i in tri] for tri in f]
        red += [r] * len(v)
        off += len(v)
    v = np.concatenate(verts)
    colors = np.stack([red, np.zeros(len(v)), np.zeros(len(v))], 1).astype(np.uint8)
    write_binary_ply(path, xyz_props(v) + rgb_props(colors), faces)
    return path


@pytest.fixture(scope="module")
def bad_scene(tmp_path_factory):
    path = write_bad_prox(tmp_path_factory.mktemp("prox") / "scenes_semantics" / "BAD_withlabels.ply")
    scene = load_scene(path)
    occ = voxelize(scene)
    return scene, occ, PenetrationMeasure.of_scene(occ, scene)


def test_bad_mesh_readings(bad_scene, body):
    scene, occ, m = bad_scene
    assert m.kind == "mesh distance" and m.floor.height == pytest.approx(0.0, abs=1e-6)
    poser = body_poser(body)
    frames = np.stack([standing(body, 1.2, 0.0), standing(body, 1.2, 0.0, -0.30)])
    prof = motion_penetration(frames, poser, m)
    assert prof.floor.count[0] == 0 and prof.objects.count[0] == 0, prof.describe(0)
    assert prof.floor.depth[1] == pytest.approx(0.30, abs=1e-3)
    hand = hand_vertices(body, standing(body, 0.0, 0.0))
    # 5 cm into the seat top (duplicated faces) at its front half, and 5 cm into the
    # backrest's front face above the seat (where the two boxes cross)
    into_seat = hand + np.array([0.0, -0.2, 0.45 - 0.05]) - [*hand[:, :2].mean(0), hand[:, 2].min()]
    assert m.object_depth(into_seat).max() == pytest.approx(0.05, abs=0.01)
    into_back = hand + np.array([0.0, 0.15 + 0.05, 0.7]) - [hand[:, 0].mean(), hand[:, 1].max(), hand[:, 2].mean()]
    assert m.object_depth(into_back).max() == pytest.approx(0.05, abs=0.01)
    # and every depth is finite and >= 0 on a cloud through the whole mesh
    rng = np.random.default_rng(0)
    cloud = rng.uniform([-1, -1, -0.5], [1, 1, 1.2], (5000, 3))
    d_obj, d_floor = m.depths(cloud)
    assert np.isfinite(d_obj).all() and (d_obj >= 0).all() and (d_floor >= 0).all()
    assert d_obj.max() < 0.5  # no point is deeper than the boxes' half thickness allows


def test_sso_only_measure_falls_back_to_the_voxels(bad_scene, body):
    _, occ, _ = bad_scene
    m = PenetrationMeasure.of_scene(occ)
    assert m.kind == "SSO voxels" and m.floor.source == "floor voxels"
    assert abs(m.floor.height) <= occ.voxel_size / 2 + 1e-6
    frames = np.stack([standing(body, 1.2, 0.0, m.floor.height), standing(body, 1.2, 0.0, m.floor.height - 0.3)])
    prof = motion_penetration(frames, body_poser(body), m)
    assert prof.penetrating_frames == 1 and prof.floor.depth[1] == pytest.approx(0.30, abs=1e-3)
    p = np.array([[0.0, -0.2, 0.45 - 0.10]])  # 10 cm into the seat: within half a voxel
    assert m.object_depth(p)[0] == pytest.approx(0.10, abs=occ.voxel_size / 2 + 0.005)


def test_no_floor_is_said_and_switches_floor_penetration_off(tmp_path, body):
    path = write_bad_prox(tmp_path / "scenes_semantics" / "NOFLOOR_withlabels.ply", with_floor=False)
    scene = load_scene(path)
    occ = voxelize(scene)
    floor = find_floor(occ, scene)
    assert floor.height is None and floor.note == NO_FLOOR_NOTE
    m = PenetrationMeasure.of_scene(occ, scene)
    prof = motion_penetration(np.stack([standing(body, 1.2, 0.0, -0.5)]), body_poser(body), m)
    assert prof.floor.count[0] == 0 and prof.note == NO_FLOOR_NOTE and NO_FLOOR_NOTE in prof.describe()


def test_unlabelled_floor_is_the_lowest_walkable_level(tmp_path):
    """A floor slab without a floor label (an 'unknown' class) is still found: the lowest
    level with free space above it over more than a square metre."""
    path = write_bad_prox(tmp_path / "scenes_semantics" / "RAW_withlabels.ply")
    scene = load_scene(path)
    scene = type(scene)(**{**scene.__dict__, "labels": np.where(scene.labels == scene.vocabulary.id_of("floor"),
                                                                  scene.vocabulary.unknown_id, scene.labels)})
    occ = voxelize(scene)
    floor = find_floor(occ, scene)
    assert floor.source == "lowest walkable faces" and floor.height == pytest.approx(0.0, abs=1e-6)


@pytest.mark.slow
def test_warm_builds_the_bvh_once_and_changes_no_reading(demo):
    scene, occ, _ = demo
    m = PenetrationMeasure.of_scene(occ, scene)
    assert m.bvh._scene is None
    assert m.warm() is m and m.bvh._scene is not None
    built = m.bvh._scene
    p = np.array([[0.0, 0.0, -0.2], [DEMO_STAND_POSE[0], DEMO_STAND_POSE[1], 0.5]])
    assert m.warm().bvh._scene is built
    np.testing.assert_allclose(m.depths(p)[1], [0.2, 0.0], atol=1e-6)
