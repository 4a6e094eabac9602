"""Scene pairing: free-floor routes, support surfaces, collision checks, placed episodes."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from ssomotion.body.model import default_body_model
from ssomotion.body.motion import Motion
from ssomotion.data import pairing as pr
from ssomotion.data.posing import BodyGeometry
from ssomotion.occupancy import voxelize
from ssomotion.scene.rooms import cluttered_room


@lru_cache(maxsize=None)
def room(seed: int, rooms_dir: str | None = None):
    return pr.load_room(seed, None if rooms_dir is None else rooms_dir)


def test_astar_shorten_and_smooth():
    free = np.ones((30, 30), bool)
    free[10:20, 0:25] = False  # a wall with a gap at the top
    cells = pr.astar(free, (5, 5), (25, 5))
    assert cells[0] == (5, 5) and cells[-1] == (25, 5)
    assert all(free[c] for c in cells)
    short = pr.shorten(free, cells)
    assert len(short) < len(cells) and all(pr._line_free(free, a, b) for a, b in zip(short, short[1:]))
    assert pr.astar(free, (5, 5), (15, 5)) is None  # goal inside the wall
    line = pr.smooth_polyline(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]), corner=0.2)
    np.testing.assert_allclose(line[[0, -1]], [[0, 0], [1, 1]])
    assert np.linalg.norm(np.diff(line, axis=0), axis=1).sum() < 2.0  # the corner is cut


def test_room_cache_matches_regeneration(tmp_path):
    r = pr.load_room(3, tmp_path)
    assert pr.room_path(tmp_path, 3).is_file()
    again = pr.load_room(3, tmp_path)  # read from the cache
    fresh = voxelize(cluttered_room(3))
    for occ in (again.occ, fresh):
        np.testing.assert_array_equal(occ.index, r.occ.index)
        np.testing.assert_array_equal(occ.label, r.occ.label)
    assert r.split == "train" and pr.load_room(pr.TEST_SEED_START, tmp_path).split == "test"


def test_routes_run_on_free_floor_around_furniture():
    r = room(1)
    rng = np.random.default_rng(0)
    route = pr.walk_route(r, rng)
    assert route is not None
    assert r.free[tuple(r.cell_of(route).T)].all()
    assert np.linalg.norm(np.diff(route, axis=0), axis=1).sum() >= 2.0


def test_support_surface_is_not_an_obstacle_but_its_back_is():
    r = room(2)
    chair = next(o for o in r.scene.objects if o.category == "chair")
    h = chair.surfaces[0]["height"]
    obst = pr.obstacles_for(r, chair, h)
    occ = r.occ
    lo = np.floor((chair.bbox[0] - occ.min_bound) / occ.voxel_size).astype(int)
    hi = np.ceil((chair.bbox[1] - occ.min_bound) / occ.voxel_size).astype(int)
    box = (slice(lo[0], hi[0]), slice(lo[1], hi[1]))
    zs = occ.min_bound[2] + (np.arange(obst.shape[2]) + 0.5) * occ.voxel_size
    assert r.obstacles[box][..., zs < h].any() and not obst[box][..., zs < h].any()
    assert obst[box][..., zs > h + 0.15].any()  # the backrest still blocks


@pytest.mark.parametrize("seed", [1, 4])
@pytest.mark.slow
def test_episodes_are_collision_free_and_supported(seed):
    bm = default_body_model()
    geom = BodyGeometry.of(bm)
    r = room(seed)
    rng = np.random.default_rng(seed)
    eps = pr.sit_episodes(r, rng, geom, bm) + pr.lie_episodes(r, rng, geom, bm)
    walk = pr.synthetic_walk_episode(r, rng, geom, bm)
    eps += [walk] if walk is not None else []
    assert eps
    idx = pr.check_vertices(bm)
    for pw in eps:
        w = pw.windows
        assert w.motion.shape[1:] == (30, 69) and pw.dir_hint.shape == (len(w), 66)
        assert np.linalg.norm(pw.dir_hint.reshape(len(w), 22, 3), axis=-1).max() <= 1.0 + 1e-5
        frame = w.anchor(0)
        world_joints = w.joints[0] @ frame.rotation.T + frame.pelvis * [1, 1, 0]
        np.testing.assert_allclose(world_joints[0, 0], frame.pelvis, atol=1e-4)
        # the window, put back into the room, stays out of the obstacles
        world = Motion(w.motion[0]).transformed(frame.rotation, frame.pelvis * [1, 1, 0], bm)
        obj = r.scene.object(pw.target) if pw.target >= 0 else None
        kind = "lie" if obj is not None and obj.category == "bed" else "seat"
        h = max((s["height"] for s in obj.surfaces), default=0.0) if obj is not None else None
        obst = pr.obstacles_for(r, obj, h, kind) if obj is not None else r.obstacles
        frac = pr.contact_fraction(r, obst, world.vertices(bm)[:, idx])
        assert frac.max() <= 0.03
        if pw.target >= 0:  # the goal pelvis rests on the supporting piece's surface
            obj = r.scene.object(pw.target)
            goal_world = frame.rotation @ pw.goal[0] + frame.pelvis * [1, 1, 0]
            support = [s for s in obj.surfaces if s["kind"] in ("seat", "lie")]
            inside = any(_in_polygon(goal_world[:2], np.asarray(s["polygon"])) for s in support)
            assert inside, (pw.clip_id, goal_world)
            assert min(abs(goal_world[2] - s["height"] - off) for s in support for off in (geom.sit_offset, geom.lie_offset)) < 0.03


def _in_polygon(p, poly) -> bool:
    # convex polygon, either winding
    e = np.roll(poly, -1, axis=0) - poly
    q = p - poly
    d = e[:, 0] * q[:, 1] - e[:, 1] * q[:, 0]
    return all(x >= -1e-9 for x in d) or all(x <= 1e-9 for x in d)
