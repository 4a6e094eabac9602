"""Procedural furniture and rooms: determinism, dimensions measured on the meshes, surfaces
on the meshes, non-intersection, margins, caps, labels and the ``scene generate`` CLI."""

from __future__ import annotations

import itertools
import json
import math
from functools import lru_cache

import numpy as np
import pytest
import trimesh

from ssomotion.cli import main
from ssomotion.scene.furniture import CATEGORIES, SEATING, SPECS, build_furniture, place
from ssomotion.scene.plyio import read_ply
from ssomotion.scene.rooms import (
    CLUTTER_CAPS,
    DEMO_FLOOR,
    DEMO_STAND_POSE,
    cluttered_room,
    demo_room,
    footprints_overlap,
)
from ssomotion.semantics.vocab import GLOBAL

SEEDS = range(30)
PIECE_SEEDS = range(12)
EXPECTED_LABEL = {
    "chair": "chair", "armchair": "chair", "stool": "stool", "sofa": "sofa", "bed": "bed",
    "dining_table": "table", "coffee_table": "table", "desk": "desk", "cabinet": "cabinet", "shelf": "shelves",
}


# --------------------------------------------------------------------------- helpers
@lru_cache(maxsize=None)
def piece(category: str, seed: int):
    return build_furniture(category, np.random.default_rng(seed))


@lru_cache(maxsize=None)
def room(seed: int):
    return cluttered_room(seed)


def top_hit(mesh: trimesh.Trimesh, xy) -> float:
    """Height of the highest mesh surface straight below (x, y) (a downward ray from 5 m)."""
    locs, _, _ = mesh.ray.intersects_location([[xy[0], xy[1], 5.0]], [[0.0, 0.0, -1.0]])
    assert len(locs), f"no surface below {xy}"
    return float(locs[:, 2].max())


def centroid(polygon) -> np.ndarray:
    """Area centroid of a simple polygon ``(N, 2)``."""
    p = np.asarray(polygon, float)
    q = np.roll(p, -1, axis=0)
    cross = p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]
    area = cross.sum() / 2
    return ((p + q) * cross[:, None]).sum(0) / (6 * area)


def to_local(xy: np.ndarray, origin, yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    d = np.asarray(xy, float) - origin
    return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1)


def oriented_boxes(scene):
    """Per object: (centre, yaw, local lo (2,), local hi (2,), z top) measured from the
    object's own vertices in its own frame (rotated back by its yaw)."""
    out = {}
    for o in scene.objects:
        v = scene.vertices[scene.instance_ids == o.instance]
        centre = v[:, :2].mean(0)
        local = to_local(v[:, :2], centre, o.yaw)
        out[o.instance] = (centre, o.yaw, local.min(0), local.max(0), v[:, 2].max())
    return out


def box_polygon(centre, yaw, lo, hi) -> np.ndarray:
    corners = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
    c, s = math.cos(yaw), math.sin(yaw)
    return corners @ np.array([[c, -s], [s, c]]).T + centre


# --------------------------------------------------------------------------- furniture
def test_piece_determinism_and_seed_variation():
    for cat in CATEGORIES:
        a = build_furniture(cat, np.random.default_rng(7))
        b = build_furniture(cat, np.random.default_rng(7))
        np.testing.assert_array_equal(a.vertices, b.vertices)
        np.testing.assert_array_equal(a.faces, b.faces)
        np.testing.assert_array_equal(a.colors, b.colors)
        assert a.surfaces == b.surfaces
        c = build_furniture(cat, np.random.default_rng(8))
        assert a.vertices.shape != c.vertices.shape or not np.allclose(a.vertices, c.vertices)
    # rng=None is deterministic too
    np.testing.assert_array_equal(build_furniture("sofa").vertices, build_furniture("sofa").vertices)


def test_fabric_colour_varies_by_seed():
    for cat in ("sofa", "armchair", "chair"):
        colours = {tuple(piece(cat, s).colors[piece(cat, s).part_of == 1][0]) for s in PIECE_SEEDS}
        assert len(colours) >= 3, f"{cat}: {colours}"


def test_colours_are_plausible():
    for cat in CATEGORIES:
        p = piece(cat, 0)
        assert p.colors.dtype == np.uint8 and p.colors.shape == p.vertices.shape
        assert len(np.unique(p.colors, axis=0)) >= 2, f"{cat} is one flat colour"
    # legs of a table are wood: red >= green >= blue
    legs = piece("dining_table", 3).colors[piece("dining_table", 3).part_of == 1].astype(int)
    assert np.all(legs[:, 0] >= legs[:, 1]) and np.all(legs[:, 1] >= legs[:, 2])


@pytest.mark.parametrize("category", CATEGORIES)
def test_parts_are_closed_and_piece_stands_on_floor(category):
    p = piece(category, 1)
    for i in np.unique(p.part_of):
        keep = p.part_of == i
        idx = np.flatnonzero(keep)
        faces = p.faces[np.all(np.isin(p.faces, idx), axis=1)]
        remap = np.full(len(p.vertices), -1)
        remap[idx] = np.arange(len(idx))
        part = trimesh.Trimesh(p.vertices[idx], remap[faces], process=True)
        assert part.is_watertight and part.volume > 0, f"{category} part {i}"
    assert p.vertices[:, 2].min() == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(p.footprint.mean(0), 0.0, atol=1e-9)
    assert p.label == GLOBAL.id_of(EXPECTED_LABEL[category])


@pytest.mark.parametrize("category", SEATING)
def test_seat_heights_measured_on_mesh(category):
    lo, hi = SPECS[category].dims["seat_height"]
    for s in PIECE_SEEDS:
        p = piece(category, s)
        seats = p.surfaces_of("seat")
        assert seats, category
        mesh = p.to_trimesh()
        for seat in seats:
            h = top_hit(mesh, centroid(seat["polygon"]))
            assert lo - 1e-6 <= h <= hi + 1e-6, f"{category} seed {s}: seat at {h:.3f} m"


def test_seat_heights_absolute_ranges():
    ranges = {"chair": (0.42, 0.48), "armchair": (0.40, 0.44), "stool": (0.45, 0.70), "sofa": (0.40, 0.45)}
    for cat, (lo, hi) in ranges.items():
        for s in PIECE_SEEDS:
            p = piece(cat, s)
            h = top_hit(p.to_trimesh(), centroid(p.surfaces_of("seat")[0]["polygon"]))
            assert lo - 1e-6 <= h <= hi + 1e-6


@pytest.mark.parametrize("category,lo,hi", [("dining_table", 0.72, 0.76), ("coffee_table", 0.40, 0.50),
                                            ("desk", 0.72, 0.76), ("cabinet", 0.80, 2.0), ("shelf", 0.80, 2.0)])
def test_top_heights_measured_on_mesh(category, lo, hi):
    for s in PIECE_SEEDS:
        p = piece(category, s)
        h = top_hit(p.to_trimesh(), centroid(p.surfaces_of("top")[0]["polygon"]))
        assert lo - 1e-6 <= h <= hi + 1e-6, f"{category} seed {s}: top at {h:.3f}"
        assert p.height == pytest.approx(h, abs=1e-6)


def test_shapes_of_seating():
    for s in PIECE_SEEDS:
        chair, arm, stool, sofa = (piece(c, s) for c in ("chair", "armchair", "stool", "sofa"))
        for p, back in ((chair, True), (arm, True), (sofa, True), (stool, False)):
            seat_h = p.surfaces_of("seat")[0]["height"]
            if back:  # a backrest rises well above the seat at the rear (-y)
                rear = p.vertices[p.vertices[:, 1] < p.footprint[:, 1].min() + 0.05]
                assert rear[:, 2].max() > seat_h + 0.3
            else:
                assert p.height == pytest.approx(seat_h, abs=1e-9)
        for p in (arm, sofa):  # armrests: mesh above the seat at both sides, in front of the back
            for side in (-1, 1):
                x = side * (p.footprint[:, 0].max() - 0.03)
                assert top_hit(p.to_trimesh(), (x, 0.3 * p.footprint[:, 1].max())) > p.surfaces_of("seat")[0]["height"] + 0.1
        width = lambda p: np.ptp(p.vertices[:, 0])  # noqa: E731
        assert width(arm) > width(chair) + 0.2
        assert 1.8 - 1e-6 <= width(sofa) <= 2.2 + 1e-6


def test_sofa_cushions_follow_width_and_seams_carry_the_lie_surface():
    narrow = build_furniture("sofa", dims={"width": 1.8, "arm_width": 0.22})
    wide = build_furniture("sofa", dims={"width": 2.2, "arm_width": 0.14})
    assert len(narrow.surfaces_of("seat")) == 2 and len(wide.surfaces_of("seat")) == 3
    for p in (narrow, wide):
        lie = p.surfaces_of("lie")[0]
        c = centroid(lie["polygon"])  # on the seam of the two-cushion sofa
        assert abs(top_hit(p.to_trimesh(), c) - lie["height"]) < 1e-6
        np.testing.assert_allclose(lie["head"], [1.0, 0.0])  # toward the +x armrest


def test_bed_dimensions_on_mesh():
    for s in PIECE_SEEDS:
        p = piece("bed", s)
        lie = p.surfaces_of("lie")[0]
        assert 0.45 - 1e-6 <= top_hit(p.to_trimesh(), centroid(lie["polygon"])) <= 0.60 + 1e-6
        mattress = np.asarray(lie["polygon"])
        assert 1.4 - 1e-6 <= np.ptp(mattress[:, 0]) <= 1.8 + 1e-6
        assert np.ptp(mattress[:, 1]) == pytest.approx(2.0)
        assert 2.0 < np.ptp(p.vertices[:, 1]) < 2.3 and np.ptp(p.vertices[:, 0]) < 1.95
        # the headboard is at the head end: the tallest vertices lie where "head" points
        head = np.asarray(lie["head"])
        tall = p.vertices[p.vertices[:, 2] > p.vertices[:, 2].max() - 1e-6]
        assert np.all(tall[:, :2] @ head > 1.0)


@pytest.mark.parametrize("category", CATEGORIES)
@pytest.mark.parametrize("pose", [(0.0, 0.0, 0.0), (1.3, -2.1, 0.7), (-0.4, 3.0, -2.5)])
def test_surfaces_lie_on_mesh_after_placement(category, pose):
    for s in range(4):
        p = place(piece(category, s), *pose, instance=3)
        assert p.instance == 3 and p.yaw == pytest.approx(math.remainder(pose[2], 2 * math.pi))
        mesh = p.to_trimesh()
        assert p.surfaces
        for surf in p.surfaces:
            c = centroid(surf["polygon"])
            assert abs(top_hit(mesh, c) - surf["height"]) < 0.02, f"{category} {surf['kind']}"
            # the polygon lies inside the piece's footprint (compared in the piece's frame)
            poly = to_local(np.asarray(surf["polygon"]), p.position, p.yaw)
            fp = to_local(p.footprint, p.position, p.yaw)
            assert np.all(poly >= fp.min(0) - 1e-9) and np.all(poly <= fp.max(0) + 1e-9)
            for key in ("front", "head"):
                if key in surf:
                    assert np.linalg.norm(surf[key]) == pytest.approx(1.0)
        fronts = [s_["front"] for s_ in p.surfaces if "front" in s_ and s_["kind"] == "seat"]
        for f in fronts:  # seats face the piece's front, (-sin yaw, cos yaw)
            np.testing.assert_allclose(f, [-math.sin(pose[2]), math.cos(pose[2])], atol=1e-9)


def test_place_moves_everything_rigidly():
    p = piece("armchair", 2)
    q = place(p, 2.0, -1.0, math.pi / 2)
    np.testing.assert_allclose(q.position, (2.0, -1.0))
    np.testing.assert_allclose(q.vertices[:, 2], p.vertices[:, 2])
    # local +y (front) maps to world -x at yaw +90 degrees
    np.testing.assert_allclose(q.surfaces[0]["front"], [-1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(q.bbox[:, :2], [[2 - np.ptp(p.vertices[:, 1]) / 2, -1 - np.ptp(p.vertices[:, 0]) / 2],
                                               [2 + np.ptp(p.vertices[:, 1]) / 2, -1 + np.ptp(p.vertices[:, 0]) / 2]], atol=1e-9)
    # placing twice composes
    r = place(place(p, 1.0, 0.0, 0.3), 0.5, 0.5, 0.4)
    np.testing.assert_allclose(r.yaw, 0.7)
    d = np.linalg.norm(r.vertices[:, :2] - r.position, axis=1)
    np.testing.assert_allclose(d, np.linalg.norm(p.vertices[:, :2], axis=1), atol=1e-9)


def test_unknown_category_and_dimension_are_errors():
    from ssomotion.errors import SSOMotionError

    with pytest.raises(SSOMotionError, match="unknown furniture category"):
        build_furniture("throne")
    with pytest.raises(SSOMotionError, match="unknown dimension"):
        build_furniture("chair", dims={"wingspan": 2.0})
    assert build_furniture("sofa", dims={"width": 2.0}).surfaces_of("lie")
    assert np.ptp(build_furniture("sofa", dims={"width": 2.0}).vertices[:, 0]) == pytest.approx(2.0)


# --------------------------------------------------------------------------- SAT
def test_footprints_overlap_separating_axis():
    sq = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    assert footprints_overlap(sq, sq + 0.5)
    assert not footprints_overlap(sq, sq + [1.2, 0.0])
    assert footprints_overlap(sq, sq + [1.05, 0.0], clearance=0.1)
    assert not footprints_overlap(sq, sq + [1.15, 0.0], clearance=0.1)
    diamond = np.array([[0, -1], [1, 0], [0, 1], [-1, 0]], float) * 0.5 + [1.55, 0.5]
    assert not footprints_overlap(sq, diamond)  # axis-aligned boxes would overlap; the SAT sees the gap
    assert footprints_overlap(sq, diamond - [0.2, 0.0])
    assert footprints_overlap(sq, sq * 0.2 + 0.4)  # containment


# --------------------------------------------------------------------------- cluttered rooms
def test_cluttered_room_determinism():
    a, b, c = cluttered_room(11), cluttered_room(11), cluttered_room(12)
    for f in ("vertices", "faces", "colors", "labels", "instance_ids"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    assert [o.to_json() for o in a.objects] == [o.to_json() for o in b.objects]
    assert a.meta == b.meta and a.name == "cluttered_11"
    assert a.vertices.shape != c.vertices.shape or not np.allclose(a.vertices, c.vertices)


@pytest.mark.parametrize("seed", SEEDS)
def test_cluttered_room_layout(seed):
    s = room(seed)
    (rx0, ry0), (rx1, ry1) = s.meta["placement_region"]
    (fx0, fy0), (fx1, fy1) = s.meta["floor"]
    assert 2.0 <= rx1 - rx0 <= 7.0 and 2.0 <= ry1 - ry0 <= 7.0
    np.testing.assert_allclose([rx0 - fx0, ry0 - fy0, fx1 - rx1, fy1 - ry1], 1.0)  # 1 m margin to the walls
    counts = {}
    for o in s.objects:
        counts[o.category] = counts.get(o.category, 0) + 1
    assert sum(counts.values()) >= 2
    assert all(counts[c] <= CLUTTER_CAPS[c] for c in counts), counts
    furn = s.instance_ids >= 0
    fv = s.vertices[furn]
    assert fv[:, 0].min() >= rx0 - 1e-9 and fv[:, 0].max() <= rx1 + 1e-9
    assert fv[:, 1].min() >= ry0 - 1e-9 and fv[:, 1].max() <= ry1 + 1e-9
    assert fv[:, 2].min() >= -1e-9
    # footprints measured from the meshes are disjoint with the requested clearance
    boxes = oriented_boxes(s)
    polys = {i: box_polygon(c, yaw, lo, hi) for i, (c, yaw, lo, hi, _) in boxes.items()}
    for i, j in itertools.combinations(polys, 2):
        assert not footprints_overlap(polys[i], polys[j], clearance=0.09), (seed, i, j)
    # and no vertex of one piece lies inside another's oriented bounding box
    for i, (c, yaw, lo, hi, top) in boxes.items():
        for o in s.objects:
            if o.instance == i:
                continue
            v = s.vertices[s.instance_ids == o.instance]
            local = to_local(v[:, :2], c, yaw)
            inside = np.all((local >= lo) & (local <= hi), axis=1) & (v[:, 2] <= top)
            assert not inside.any(), (seed, i, o.instance)


def test_cluttered_rooms_use_every_category_and_vary_counts():
    seen, totals = set(), set()
    for seed in SEEDS:
        cats = [o.category for o in room(seed).objects]
        seen.update(cats)
        totals.add(len(cats))
    assert seen == set(CLUTTER_CAPS)
    assert len(totals) >= 4


@pytest.mark.parametrize("seed", range(0, 30, 3))
def test_room_labels_and_instances(seed):
    s = room(seed)
    labels, inst = s.labels, s.instance_ids
    floor, wall = GLOBAL.id_of("floor"), GLOBAL.id_of("wall")
    assert labels.shape == inst.shape == (len(s.vertices),)
    fz = s.vertices[labels == floor, 2]
    assert len(fz) and fz.max() == pytest.approx(0.0) and fz.min() >= -0.06
    wv = s.vertices[labels == wall]
    assert 2.6 <= wv[:, 2].max() <= 3.0
    assert np.all(inst[(labels == floor) | (labels == wall)] == -1)
    assert sorted(np.unique(inst[inst >= 0]).tolist()) == [o.instance for o in s.objects]
    for o in s.objects:
        mask = inst == o.instance
        assert np.all(labels[mask] == o.label)
        assert GLOBAL.names[o.label] == EXPECTED_LABEL[o.category]
        np.testing.assert_allclose(o.bbox, [s.vertices[mask].min(0), s.vertices[mask].max(0)])
        kinds = {x["kind"] for x in o.surfaces}
        assert kinds, o.category
        if o.category in SEATING:
            assert "seat" in kinds
        if o.category in ("bed", "sofa"):
            assert "lie" in kinds
    # the mesh is one scene: every furniture surface lies on it
    mesh = s.to_trimesh()
    for o in s.objects:
        for surf in o.surfaces:
            assert abs(top_hit(mesh, centroid(surf["polygon"])) - surf["height"]) < 0.02


# --------------------------------------------------------------------------- demo room
def test_demo_room():
    s = demo_room()
    assert s.name == "demo_room"
    np.testing.assert_array_equal(s.vertices, demo_room().vertices)
    cats = [o.category for o in s.objects]
    for need in ("sofa", "coffee_table", "dining_table", "bed", "shelf", "cabinet"):
        assert need in cats
    assert cats.count("chair") + cats.count("armchair") >= 4
    (x0, y0), (x1, y1) = DEMO_FLOOR
    assert 5.5 <= x1 - x0 <= 6.5 and 4.5 <= y1 - y0 <= 5.5
    fv = s.vertices[s.instance_ids >= 0]
    assert fv[:, 0].min() > x0 and fv[:, 0].max() < x1 and fv[:, 1].min() > y0 and fv[:, 1].max() < y1
    boxes = oriented_boxes(s)
    polys = {i: box_polygon(c, yaw, lo, hi) for i, (c, yaw, lo, hi, _) in boxes.items()}
    for i, j in itertools.combinations(polys, 2):
        assert not footprints_overlap(polys[i], polys[j], clearance=0.03), (i, j)
    # a clear walkable area in the middle of the room
    mid = (np.abs(fv[:, 0] - 0.0) < 0.6) & (np.abs(fv[:, 1]) < 0.35)
    assert not mid.any()


def test_demo_stand_pose_is_free_and_next_to_a_chair():
    s = demo_room()
    x, y, heading = DEMO_STAND_POSE
    p = np.array([x, y])
    polys = {i: box_polygon(c, yaw, lo, hi) for i, (c, yaw, lo, hi, _) in oriented_boxes(s).items()}
    gaps = {o.instance: point_polygon_distance(p, polys[o.instance]) for o in s.objects}
    assert min(gaps.values()) > 0.3  # a body of radius 0.3 m fits
    chair_gap = min(gaps[o.instance] for o in s.objects if o.category in ("chair", "armchair"))
    assert chair_gap < 0.5
    assert -180.0 <= heading <= 180.0


def point_polygon_distance(p: np.ndarray, poly: np.ndarray) -> float:
    """Distance from ``p`` to the boundary of convex ``poly`` (0 when inside)."""
    if footprints_overlap(poly, np.array([p, p + [1e-9, 0], p + [0, 1e-9]])):
        return 0.0
    a, b = poly, np.roll(poly, -1, axis=0)
    t = np.clip(np.einsum("ij,ij->i", p - a, b - a) / np.einsum("ij,ij->i", b - a, b - a), 0, 1)
    return float(np.linalg.norm(a + t[:, None] * (b - a) - p, axis=1).min())


# --------------------------------------------------------------------------- CLI
@pytest.mark.parametrize("argv,name", [(["--seed", "5"], "cluttered_5"), (["--kind", "demo"], "demo_room")])
def test_cli_generate_writes_both_files(tmp_path, capsys, argv, name):
    assert main(["scene", "generate", *argv, "-o", str(tmp_path / "out")]) == 0
    ply_path, json_path = tmp_path / "out" / f"{name}.ply", tmp_path / "out" / f"{name}.objects.json"
    assert str(ply_path) in capsys.readouterr().out
    expected = demo_room() if name == "demo_room" else cluttered_room(5)
    ply = read_ply(ply_path)
    v = ply.elements["vertex"]
    for prop in ("x", "y", "z", "red", "green", "blue", "label", "instance"):
        assert prop in v
    np.testing.assert_allclose(np.stack([v["x"], v["y"], v["z"]], 1), expected.vertices, atol=1e-6)
    np.testing.assert_array_equal(v["label"], expected.labels)
    np.testing.assert_array_equal(v["instance"], expected.instance_ids)
    np.testing.assert_array_equal(np.stack([v["red"], v["green"], v["blue"]], 1), expected.colors)
    doc = json.loads(json_path.read_text())
    objects = doc["objects"] if isinstance(doc, dict) else doc
    assert [o["category"] for o in objects] == [o.category for o in expected.objects]
    for o in objects:
        assert {"category", "label", "label_name", "instance", "bbox", "yaw", "surfaces"} <= set(o)
        assert o["label_name"] == EXPECTED_LABEL[o["category"]]
    assert not [p for p in (tmp_path / "out").iterdir() if p.name.startswith(".")]  # no temp files left


def test_cli_scene_without_action_prints_help(capsys):
    assert main(["scene"]) == 2
    assert "generate" in capsys.readouterr().out
