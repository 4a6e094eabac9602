"""Benchmark episodes: deterministic, within their rules, versioned and saved as JSON."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from ssomotion.body.heading import heading_towards
from ssomotion.errors import InputFileError, ValueRangeError
from ssomotion.evaluation.episodes import (
    BENCHMARK_VERSION,
    LIE_OBJECTS,
    SIT_OBJECTS,
    EpisodeSet,
    InteractionConfig,
    LocomotionConfig,
    benchmark_episodes,
    interaction_episodes,
    load_benchmark,
    locomotion_episodes,
    prediction_episodes_from_indices,
    save_benchmark,
    scene_episodes,
)
from ssomotion.evaluation.scenes import SceneSpec, build_scenes, find_seats, object_anchors
from ssomotion.synthesis.surfaces import inside_polygon
from ssomotion.evaluation.walkability import FootprintWalkable, WalkableRaster, polygon_signed_distance


@pytest.fixture(scope="module")
def bench():
    return benchmark_episodes()


def _angle(a: float, b: float) -> float:
    return abs(math.remainder(a - b, 2 * math.pi))


@pytest.mark.slow
def test_default_benchmark_sizes_and_determinism(bench):
    assert {k: len(v) for k, v in bench.items()} == {"locomotion": 50, "sit": 10, "lie": 10}
    again = benchmark_episodes()
    for task in bench:
        assert again[task] == bench[task] and again[task].digest == bench[task].digest
        assert bench[task].version == BENCHMARK_VERSION
    assert benchmark_episodes(seed=1)["locomotion"].digest != bench["locomotion"].digest
    assert len({s.digest for s in bench.values()}) == 3


#: The digests of BENCHMARK_VERSION's episode lists. When a change to the rooms, the furniture
#: or the generators moves them, bump BENCHMARK_VERSION and update these (results of two
#: versions are not comparable).
PINNED = {"ssomotion-bench-1": {"locomotion": "3572e22ea6a86547", "sit": "75fd33c9937ba7f9", "lie": "c8a91c5e9d8dfbb2"}}


def test_benchmark_is_pinned_to_its_version(bench):
    got = {task: s.digest for task, s in bench.items()}
    assert got == PINNED.get(BENCHMARK_VERSION), (
        f"the benchmark episodes changed ({got}); bump BENCHMARK_VERSION and pin the new digests")


def test_locomotion_episodes_follow_the_rule(bench):
    cfg = LocomotionConfig()
    loco = bench["locomotion"]
    scenes = build_scenes(loco)
    assert len(scenes) == 5 and all(s.kind == "cluttered_room" for s in scenes)
    per_room = {}
    for e in loco:
        scene = scenes[e.scene]
        walk = FootprintWalkable.of(scene, cfg.agent_radius)
        assert walk(np.array([e.start, e.goal])).all()
        assert cfg.min_dist <= e.distance <= cfg.max_dist
        assert _angle(e.heading, heading_towards(e.start, e.goal)) <= cfg.heading_noise + 1e-6
        # start and goal lie on opposite sides of a line through the straddled object's centre,
        # both within its box grown by the crop margin
        box = scene.object(e.around).bbox[:, :2]
        for p in (e.start, e.goal):
            assert np.all(np.asarray(p) >= box[0] - cfg.crop_margin - 1e-9) and np.all(np.asarray(p) <= box[1] + cfg.crop_margin + 1e-9)
        per_room[e.scene] = per_room.get(e.scene, 0) + 1
    assert set(per_room.values()) == {10}


@pytest.mark.parametrize("action", ["sit", "lie"])
def test_interaction_episodes_follow_the_rule(bench, action):
    cfg = InteractionConfig()
    eps = bench[action]
    assert [(e.category, e.scene.seed) for e in eps] == list(SIT_OBJECTS if action == "sit" else LIE_OBJECTS)
    kind = "seat" if action == "sit" else "lie"
    for e, (spec, scene) in zip(eps, build_scenes(eps).items()):
        assert e.scene == spec and e.action == action and len(scene.objects) == 1
        obj = scene.object(e.instance)
        assert obj.category == e.category
        surf = [s for s in obj.surfaces if s["kind"] == kind]
        assert any(polygon_signed_distance(np.array([e.target[:2]]), np.array(s["polygon"]))[0] < 0 for s in surf)
        assert any(abs(s["height"] - e.target[2]) < 1e-6 for s in surf)
        assert e.facing is not None and math.hypot(*e.facing) == pytest.approx(1.0)
        d = math.dist(e.start, e.target[:2])
        assert cfg.min_dist <= d <= cfg.max_dist
        assert FootprintWalkable.of(scene, cfg.agent_radius)(np.array([e.start]))[0]
        assert _angle(e.heading, heading_towards(e.start, e.target)) <= cfg.heading_noise + 1e-6


def test_json_round_trip_and_tamper_check(bench, tmp_path):
    paths = save_benchmark(bench, tmp_path)
    assert sorted(p.name for p in paths.values()) == ["lie.json", "locomotion.json", "sit.json"]
    loaded = load_benchmark(tmp_path)
    assert all(loaded[t] == bench[t] for t in bench)
    d = json.loads(paths["sit"].read_text())
    assert d["digest"] == bench["sit"].digest and d["version"] == BENCHMARK_VERSION
    d["episodes"][0]["start"][0] += 0.5  # someone edits a start
    paths["sit"].write_text(json.dumps(d))
    with pytest.raises(InputFileError, match="digest"):
        EpisodeSet.load(paths["sit"])
    (tmp_path / "broken.json").write_text("{not json")
    with pytest.raises(InputFileError):
        EpisodeSet.load(tmp_path / "broken.json")
    assert not list(tmp_path.glob(".*"))  # no temporary files left behind


def test_scene_spec_rebuilds_and_validates(tmp_path):
    a = SceneSpec("cluttered_room", seed=90_000)
    assert a.build().name == a.name == "cluttered_90000"
    s = SceneSpec("single_object", seed=2, category="bed", yaw=0.5)
    assert s.build().objects[0].category == "bed" and SceneSpec.from_json(s.to_json()) == s
    with pytest.raises(ValueRangeError):
        SceneSpec("cluttered_room")
    with pytest.raises(ValueRangeError):
        SceneSpec("unknown")
    assert SceneSpec("file", path=str(tmp_path / "room.ply")).name == "room"


def test_walkable_helpers():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    d = polygon_signed_distance(np.array([[0.5, 0.5], [2.0, 0.5], [1.3, 1.4]]), square)
    assert d == pytest.approx([-0.5, 1.0, 0.5])
    two_rooms = lambda xy: np.abs(xy[:, 0]) > 0.2  # a wall along x = 0  # noqa: E731
    r = WalkableRaster.of(two_rooms, (-2, -1), (2, 1), 0.1)
    left, right = r.region_of(np.array([[-1.0, 0.0], [1.0, 0.0]]))
    assert left and right and left != right and r.region_of(np.array([[0.0, 0.0]]))[0] == 0
    assert heading_towards((0, 0), (0, 1)) == pytest.approx(0.0)
    assert heading_towards((0, 0), (-1, 0)) == pytest.approx(math.pi / 2)  # 90 degrees faces -x


@pytest.mark.slow
def test_user_scene_episodes_from_objects_and_from_its_sso():
    from ssomotion.occupancy import voxelize
    from ssomotion.scene.rooms import demo_room

    scene = demo_room()
    walk = FootprintWalkable.of(scene, 0.2)
    spec = SceneSpec("demo_room")
    eps = scene_episodes(scene, spec, walk, pairs=4, seed=3)
    assert len(eps["locomotion"]) == 4 and len(eps["sit"]) == 7 and len(eps["lie"]) == 2  # one per seating piece
    assert eps["sit"] == scene_episodes(scene, spec, walk, pairs=4, seed=3)["sit"]
    # without annotations the seats come from the SSO
    occ = voxelize(scene)
    seats = find_seats(occ)
    assert sorted(s.label for s in seats) == ["bed"] + ["chair"] * 6 + ["sofa"]
    for s in seats:
        assert 0.4 <= s.target[2] <= 0.6
        assert np.hypot(*s.facing) == pytest.approx(1.0, abs=1e-5)
        assert inside_polygon(s.target[:2], np.asarray(s.polygon))
    # the same surface the planner sits on: each candidate's target is the centroid of
    # choose_surface on the planner's object of that instance
    from ssomotion.synthesis.config import TargetConfig
    from ssomotion.synthesis.navigation import floor_height
    from ssomotion.synthesis.objects import objects_from_occupancy
    from ssomotion.synthesis.surfaces import choose_surface, polygon_frame

    objs = {o.instance: o for o in objects_from_occupancy(occ)}
    cfg = TargetConfig()
    for s in seats:
        surf = choose_surface(objs[s.instance], "sit", occ, floor_height(occ), None, cfg.bed_edge_depth, cfg.surfaces)
        assert polygon_frame(surf)[1] == pytest.approx(s.target[:2], abs=1e-5)
        assert surf["height"] == pytest.approx(s.target[2], abs=1e-5)
    # the demo room's sofa faces +y (it stands against the wall behind it, -y) and its chairs
    # face their tables: the SSO facing agrees with the annotated one within 45 degrees
    annotated = {a.category: a.facing for a in object_anchors(scene, "seat") if a.category == "sofa"}
    sofa = next(s for s in seats if s.label == "sofa")
    assert np.dot(sofa.facing, annotated["sofa"]) > math.cos(math.radians(45))
    lies = find_seats(occ, "lie")
    assert sorted(s.label for s in lies) == ["bed", "sofa"]
    with pytest.raises(ValueRangeError):
        find_seats(occ, "jump")
    bare = dataclasses.replace(scene, objects=())
    eps = scene_episodes(bare, spec, walk, occupancy=occ, pairs=3)
    assert len(eps["sit"]) == 8 and len(eps["lie"]) == 2
    e = eps["sit"].episodes[0]
    assert e.facing is not None and e.polygon is not None and inside_polygon(e.target[:2], np.asarray(e.polygon))


def test_prediction_episodes(tmp_path):
    s = prediction_episodes_from_indices(tmp_path, range(3))
    assert [e.id for e in s] == ["prediction/test/000000", "prediction/test/000001", "prediction/test/000002"]
    assert s.episodes[0].horizon == 30 and s.episodes[0].history == 1
    assert EpisodeSet.load(s.save(tmp_path / "prediction.json")) == s
    with pytest.raises(ValueRangeError):
        prediction_episodes_from_indices(tmp_path, [0], horizon=0)


def test_custom_generators_take_their_arguments():
    few = locomotion_episodes(room_seeds=(5,), config=LocomotionConfig(pairs_per_room=3, min_dist=1.0, max_dist=2.0))
    assert len(few) == 3 and all(1.0 <= e.distance <= 2.0 for e in few)
    one = interaction_episodes("lie", objects=[("sofa", 9)])
    assert len(one) == 1 and one.episodes[0].id == "lie/sofa_9"
    with pytest.raises(ValueRangeError):
        interaction_episodes("lie", objects=[("chair", 1)])  # a chair has no lie surface
    with pytest.raises(ValueRangeError):
        interaction_episodes("jump")


@pytest.mark.slow
def test_starts_and_goals_are_walkable_on_the_navigation_loose_map(bench):
    nav = pytest.importorskip("ssomotion.synthesis.navigation")
    from ssomotion.occupancy import voxelize

    for task, s in bench.items():
        maps = {spec: nav.WalkableMap.from_occupancy(voxelize(scene), "loose") for spec, scene in build_scenes(s).items()}
        for e in s:
            pts = np.array([e.start, e.goal] if task == "locomotion" else [e.start])
            assert maps[e.scene].is_walkable(pts).all(), e.id


def test_episodes_for_a_scene_file_with_the_navigation_map(tmp_path):
    nav = pytest.importorskip("ssomotion.synthesis.navigation")
    from ssomotion.occupancy import voxelize
    from ssomotion.scene.loaders import save_scene
    from ssomotion.scene.rooms import demo_room

    bare = dataclasses.replace(demo_room(), objects=(), meta={})  # a scan: no annotations
    spec = SceneSpec("file", path=str(save_scene(bare, tmp_path / "scan.ply")))
    scene = spec.build()
    occ = voxelize(scene)
    loose = nav.WalkableMap.from_occupancy(occ, "loose")
    eps = scene_episodes(scene, spec, loose, occupancy=occ, pairs=3, seed=1)
    assert len(eps["locomotion"]) == 3 and len(eps["sit"]) >= 6 and len(eps["lie"]) == 2
    for s in eps.values():
        assert all(e.scene == spec for e in s)
        assert loose.is_walkable(np.array([e.start for e in s])).all()
    assert EpisodeSet.load(eps["sit"].save(tmp_path / "sit.json")) == eps["sit"]
