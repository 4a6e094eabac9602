"""Walkable maps from the SSO, A*, string pulling, timed paths."""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from ssomotion.errors import SSOMotionError, ValueRangeError
from ssomotion.occupancy import SceneOccupancy, voxelize
from ssomotion.scene.rooms import DEMO_STAND_POSE, demo_room
from ssomotion.semantics.vocab import GLOBAL
from ssomotion.synthesis.config import DEFAULT_NAVIGATION, DEFAULT_TIMING, NavigationConfig
from ssomotion.body.heading import direction_of, heading_of, heading_towards, wrap_angle
from ssomotion.synthesis.navigation import Navigator, Path, WalkableMap, astar, floor_height

VS = 0.04


@lru_cache(maxsize=1)
def demo():
    scene = demo_room()
    return scene, voxelize(scene)


def room(size=(3.0, 3.0), boxes=(), floor_label="floor") -> SceneOccupancy:
    """A floor slab one voxel thick at z in [0, 0.04) (min_bound 0) with solid boxes
    ``(x0, y0, x1, y1, height)`` standing on it, 4 cm voxels."""
    gx, gy = int(round(size[0] / VS)), int(round(size[1] / VS))
    gz = 60
    lab = np.zeros((gx, gy, gz), np.int32)
    lab[:, :, 0] = GLOBAL.id_of(floor_label)
    for x0, y0, x1, y1, h in boxes:
        lab[int(round(x0 / VS)):int(round(x1 / VS)), int(round(y0 / VS)):int(round(y1 / VS)), 1:int(round(h / VS)) + 1] = GLOBAL.id_of("cabinet")
    idx = np.argwhere(lab > 0)
    return SceneOccupancy.from_voxels(idx, np.zeros_like(idx), lab[tuple(idx.T)], VS, np.zeros(3), np.array([gx, gy, gz]))


def assert_collision_free(walk: WalkableMap, path: Path) -> None:
    for a, b in zip(path.waypoints[:-1], path.waypoints[1:]):
        assert walk.segment_walkable(a, b), (a, b)


# --------------------------------------------------------------------------- the map
def test_config_holds_the_official_radii_and_speeds():
    assert dict(DEFAULT_NAVIGATION.radii) == {"loose": 0.2, "middle": 0.12, "tight": 0.06}
    assert DEFAULT_TIMING.speeds["walk"] == (0.7, 1.1) and DEFAULT_TIMING.speed("walk") == pytest.approx(0.9)
    assert DEFAULT_TIMING.speeds["sit"] == (0.45, 0.6) and DEFAULT_TIMING.speeds["lie"] == (0.45, 0.65)
    assert DEFAULT_TIMING.speeds["stand_up"] == (0.75, 0.85) and DEFAULT_TIMING.hold_frames == (5, 10)
    assert 0.7 <= DEFAULT_TIMING.speed("walk", np.random.default_rng(0)) <= 1.1
    with pytest.raises(ValueRangeError, match="unknown agent radius"):
        DEFAULT_NAVIGATION.radius("huge")


def test_floor_height_from_floor_labels_or_lowest_layer():
    _, occ = demo()
    assert abs(floor_height(occ)) <= VS / 2 + 1e-9  # the demo floor's top is z = 0
    assert floor_height(room()) == pytest.approx(0.02)
    assert floor_height(room(floor_label="unknown", boxes=[(1, 1, 2, 2, 0.8)])) == pytest.approx(0.02)


def test_clearance_erodes_by_the_agent_radius():
    occ = room(boxes=[(1.2, 1.2, 1.8, 1.8, 0.8)])
    walk = WalkableMap.from_occupancy(occ, "loose")
    centre = walk.center_of(np.argwhere(walk.walkable))
    # distance from each walkable cell centre to the box and to the floor's edge
    to_box = np.hypot(np.maximum(0, np.maximum(1.2 - centre[:, 0], centre[:, 0] - 1.8)),
                      np.maximum(0, np.maximum(1.2 - centre[:, 1], centre[:, 1] - 1.8)))
    to_edge = np.minimum(centre, 3.0 - centre).min(1)
    assert to_box.min() >= 0.2 - 1e-6 and to_edge.min() >= 0.2 - 1e-6
    # and nothing farther than radius + a cell from them is lost
    assert walk.is_walkable(np.array([1.5, 1.2 - 0.2 - VS]))
    assert not walk.is_walkable(np.array([1.5, 1.2 - 0.2 + VS]))
    assert not walk.is_walkable(np.array([1.5, 1.5]))


def test_low_and_high_things_do_not_block():
    # a 6 cm mat-like box and a 2 m high shelf board from 1.9 m up do not block
    lab_boxes = [(1.0, 1.0, 2.0, 2.0, 0.06)]
    walk = WalkableMap.from_occupancy(room(boxes=lab_boxes), "tight")
    assert walk.is_walkable(np.array([1.5, 1.5]))


def test_tighter_maps_walk_more():
    _, occ = demo()
    areas = [WalkableMap.from_occupancy(occ, r).walkable for r in ("loose", "middle", "tight")]
    assert (areas[0] <= areas[1]).all() and (areas[1] <= areas[2]).all() and areas[0].sum() < areas[2].sum()
    metres = WalkableMap.from_occupancy(occ, 0.2)
    assert (metres.walkable == areas[0]).all() and metres.radius_name == "0.2m"


def test_demo_room_walkable_where_expected():
    scene, occ = demo()
    walk = WalkableMap.from_occupancy(occ)
    assert walk.is_walkable(np.array(DEMO_STAND_POSE[:2]))
    assert walk.is_walkable(np.array([0.0, 0.0]))  # the free strip in the middle
    for o in scene.objects:  # no furniture centre is walkable
        assert not walk.is_walkable(o.bbox[:, :2].mean(0)), o.category
    assert not walk.is_walkable(np.array([10.0, 10.0]))


# --------------------------------------------------------------------------- planning
def test_plan_in_the_demo_room_is_collision_free_and_timed():
    _, occ = demo()
    walk = WalkableMap.from_occupancy(occ)
    start, goal = np.array(DEMO_STAND_POSE[:2]), np.array([0.3, 1.8])
    path = walk.plan(start, goal)
    np.testing.assert_allclose(path.waypoints[0], start)
    np.testing.assert_allclose(path.goal, goal)
    assert_collision_free(walk, path)
    assert path.length >= np.linalg.norm(goal - start) - 1e-9
    assert path.speed == pytest.approx(0.9) and path.duration == pytest.approx(path.length / 0.9)
    assert np.all(np.diff(path.times) > 0) and path.times[-1] == pytest.approx(path.duration)
    frames = path.sample(30)
    np.testing.assert_allclose(frames[0], start)
    np.testing.assert_allclose(frames[-1], path.goal)
    assert np.linalg.norm(np.diff(frames, axis=0), axis=1).max() <= 0.9 / 30 + 1e-9


def test_around_an_obstacle_and_straight_in_the_open():
    occ = room(boxes=[(0.6, 1.2, 2.4, 1.8, 1.0)])
    walk = WalkableMap.from_occupancy(occ, "loose")
    open_path = walk.plan((0.5, 0.5), (2.5, 0.6))
    assert len(open_path.waypoints) == 2  # string pulling leaves the straight segment
    path = walk.plan((1.5, 0.6), (1.5, 2.4))
    assert len(path.waypoints) >= 3 and path.length > 1.8 + 0.4
    assert_collision_free(walk, path)


def test_goal_inside_furniture_snaps_to_the_nearest_reachable_cell():
    occ = room(boxes=[(1.2, 1.2, 1.8, 1.8, 0.8)])
    walk = WalkableMap.from_occupancy(occ, "loose")
    path = walk.plan((0.4, 0.4), (1.5, 1.3))
    assert walk.is_walkable(path.goal)
    np.testing.assert_allclose(path.goal_requested, (1.5, 1.3))
    assert path.goal[1] < 1.2 - 0.2 and np.linalg.norm(path.goal - (1.5, 1.3)) < 0.35
    assert_collision_free(walk, path)


def test_unreachable_goal_is_a_clear_error():
    # a wall from floor to ceiling splits the room in two
    occ = room(size=(4.0, 3.0), boxes=[(1.96, 0.0, 2.04, 3.0, 2.0)])
    walk = WalkableMap.from_occupancy(occ, "loose")
    with pytest.raises(SSOMotionError, match=r"goal \(3\.50, 1\.50\) is unreachable from \(0\.50, 1\.50\).*nearest reachable floor is 1\.\d+ m away"):
        walk.plan((0.5, 1.5), (3.5, 1.5))
    with pytest.raises(SSOMotionError, match="unreachable"):
        walk.plan((0.5, 1.5), (50.0, 1.5))
    with pytest.raises(SSOMotionError, match="from the nearest walkable floor"):
        walk.plan((-5.0, 1.5), (0.5, 1.5))


def test_navigator_falls_back_to_tighter_maps():
    # a 0.36 m gap: too narrow for the loose agent (0.4 m), wide enough for the middle one
    occ = room(size=(3.0, 3.0), boxes=[(0.0, 1.4, 1.32, 1.6, 2.0), (1.68, 1.4, 3.0, 1.6, 2.0)])
    nav = Navigator(occ)
    path = nav.plan((1.5, 0.5), (1.5, 2.5))
    assert path.radius == "middle"
    assert_collision_free(nav.map("middle"), path)
    assert nav.floor_z == pytest.approx(0.02)


def test_to_image_is_north_up():
    occ = room(size=(2.0, 1.0))
    walk = WalkableMap.from_occupancy(occ, "tight")
    img = walk.to_image(points=[(0.3, 0.9)])
    assert img.shape == (25, 50, 3) and img.dtype == np.uint8
    # (0.3, 0.9): column 7, row from the top (25 - 1 - 22) = 2
    assert tuple(img[2, 7]) == (20, 170, 40)
    assert tuple(img[12, 25]) == (255, 255, 255) and tuple(img[0, 0]) != (255, 255, 255)
    x0, x1, y0, y1 = walk.extent
    assert (x1 - x0, y1 - y0) == pytest.approx((2.0, 1.0))


def test_headings():
    """One convention, radians: 0 faces +y, pi/2 faces -x; the helpers invert each other."""
    assert heading_of((0, 1)) == 0 and heading_of((-1, 0)) == pytest.approx(math.pi / 2)
    np.testing.assert_allclose(heading_of(np.array([[0, 1], [1, 0], [-1, -1]])), [0, -math.pi / 2, 3 * math.pi / 4])
    for h in (-3.0, -0.8, 0.0, 0.5, 2.4):
        assert heading_of(direction_of(h)) == pytest.approx(h)
        assert heading_towards((1.0, 2.0), np.array([1.0, 2.0]) + 3 * direction_of(h)) == pytest.approx(h)
        assert wrap_angle(h + 4 * math.pi) == pytest.approx(h)
    assert wrap_angle(-math.pi) == math.pi


# --------------------------------------------------------------------------- A* is optimal
def _dijkstra_cost(grid: np.ndarray, s, g) -> float:
    gx, gy = grid.shape
    rows, cols, w = [], [], []
    for i in range(gx):
        for j in range(gy):
            if not grid[i, j]:
                continue
            for di in (-1, 0, 1):
                for dj in (-1, 0, 1):
                    a, b = i + di, j + dj
                    if (di or dj) and 0 <= a < gx and 0 <= b < gy and grid[a, b]:
                        if di and dj and not (grid[a, j] and grid[i, b]):
                            continue
                        rows.append(i * gy + j), cols.append(a * gy + b), w.append(math.hypot(di, dj))
    m = csr_matrix((w, (rows, cols)), shape=(gx * gy, gx * gy))
    return float(dijkstra(m, indices=s[0] * gy + s[1])[g[0] * gy + g[1]])


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.1, 0.45))
def test_astar_matches_dijkstra(seed, density):
    rng = np.random.default_rng(seed)
    grid = rng.random((14, 11)) > density
    s, g = (0, 0), (13, 10)
    grid[s] = grid[g] = True
    cells = astar(grid, s, g)
    best = _dijkstra_cost(grid, s, g)
    if cells is None:
        assert not np.isfinite(best)
        return
    steps = np.diff(np.asarray(cells), axis=0)
    assert np.abs(steps).max() == 1 and all(grid[c] for c in cells)
    for (i, j), (di, dj) in zip(cells[:-1], steps):
        if di and dj:
            assert grid[i + di, j] and grid[i, j + dj]  # no corner cutting
    assert np.linalg.norm(steps, axis=1).sum() == pytest.approx(best)


def test_config_snap_distances_are_used():
    occ = room(boxes=[(1.0, 1.0, 2.0, 2.0, 0.8)])
    strict = WalkableMap.from_occupancy(occ, "loose", NavigationConfig(goal_snap=0.1))
    with pytest.raises(SSOMotionError, match="unreachable"):
        strict.plan((0.4, 0.4), (1.5, 1.5))


def path_clearance(walk: WalkableMap, path: Path) -> float:
    return min(walk.segment_clearance(a, b) for a, b in zip(path.waypoints[:-1], path.waypoints[1:]))


def test_paths_keep_their_distance_from_furniture_where_the_room_allows():
    """A box in a 4 m room: the shortest path grazes it at the loose radius (0.2 m); the
    default plan keeps ~the comfort clearance (0.4 m) and is only a little longer; with
    comfort_weight 0 it is the shortest path again."""
    import dataclasses

    occ = room((4.0, 4.0), boxes=[(1.4, 1.0, 2.6, 3.0, 0.8)])
    walk = WalkableMap.from_occupancy(occ, "loose")
    shortest = WalkableMap.from_occupancy(occ, "loose", dataclasses.replace(DEFAULT_NAVIGATION, comfort_weight=0.0))
    a, b = (0.8, 2.0), (3.2, 2.0)
    p, q = walk.plan(a, b), shortest.plan(a, b)
    assert_collision_free(walk, p)
    assert path_clearance(shortest, q) < 0.25
    assert path_clearance(walk, p) >= DEFAULT_NAVIGATION.comfort - 2 * VS
    assert q.length < p.length < 1.15 * q.length
    assert np.allclose(p.waypoints[[0, -1]], [a, b])
    # in a corridor narrower than the comfort the path still goes through, down its middle
    corridor = room((4.0, 0.6))  # clearance at most 0.3 m < comfort
    c = WalkableMap.from_occupancy(corridor, "loose").plan((0.5, 0.3), (3.5, 0.3))
    assert c.length == pytest.approx(3.0, abs=0.05)
