"""The numpy primitives of ``ssomotion.scene.primitives`` are trimesh's boxes and cylinders
exactly (vertices, their order, faces), so the procedural rooms come out as they did when
they were built with trimesh, which they no longer import."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import trimesh

from ssomotion.scene import furniture, rooms
from ssomotion.scene.primitives import Mesh, box_mesh, cylinder_mesh


def _trimesh_box(bounds) -> Mesh:
    m = trimesh.creation.box(bounds=np.array(bounds, float))
    return Mesh(m.vertices, m.faces)


def _trimesh_cylinder(radius, height, sections=32, center=(0.0, 0.0, 0.0)) -> Mesh:
    tf = trimesh.transformations.translation_matrix(center)
    m = trimesh.creation.cylinder(radius=radius, height=height, sections=sections, transform=tf)
    return Mesh(m.vertices, m.faces)


def _same(a: Mesh, b: Mesh) -> bool:
    return (np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
            and a.vertices.dtype == b.vertices.dtype and a.faces.dtype == b.faces.dtype)


def test_boxes_are_trimesh_boxes():
    rng = np.random.default_rng(0)
    for _ in range(50):
        lo = rng.uniform(-3, 3, 3)
        bounds = np.stack([lo, lo + rng.uniform(0.001, 2.0, 3)])
        assert _same(box_mesh(bounds), _trimesh_box(bounds))


@pytest.mark.parametrize("sections", [3, 8, 16, 24, 33])
def test_cylinders_are_trimesh_cylinders(sections):
    rng = np.random.default_rng(sections)
    centers = [(0.0, 0.0, 0.0), (0.0, 0.0, 0.3), (1e-9, 0.0, 0.0)] + [tuple(rng.uniform(-3, 3, 3)) for _ in range(20)]
    for c in centers:
        r, h = rng.uniform(0.005, 0.5), rng.uniform(0.01, 2.0)
        ours = cylinder_mesh(r, h, sections, center=c)
        assert _same(ours, _trimesh_cylinder(r, h, sections, c)), (r, h, c)
        assert len(ours.vertices) == 2 * sections + 2 and len(ours.faces) == 4 * sections  # closed, caps merged


def _scene_arrays(scene):
    return (scene.vertices, scene.faces, scene.colors, scene.labels, scene.instance_ids)


def _trimesh_primitives(monkeypatch):
    monkeypatch.setattr(furniture, "box_mesh", _trimesh_box)
    monkeypatch.setattr(furniture, "cylinder_mesh", _trimesh_cylinder)
    monkeypatch.setattr(rooms, "box_mesh", _trimesh_box)


def test_rooms_are_the_rooms_trimesh_built(monkeypatch):
    """The demo room and cluttered rooms (round legs included) equal the ones built with
    trimesh's primitives, array for array."""
    ours = [rooms.demo_room(), rooms.cluttered_room(3), rooms.cluttered_room(11)]
    _trimesh_primitives(monkeypatch)
    theirs = [rooms.demo_room(), rooms.cluttered_room(3), rooms.cluttered_room(11)]
    for a, b in zip(ours, theirs):
        for x, y in zip(_scene_arrays(a), _scene_arrays(b)):
            assert np.array_equal(x, y) and x.dtype == y.dtype, a.name
        assert [o.to_json() for o in a.objects] == [o.to_json() for o in b.objects]
        assert a.meta == b.meta


def test_every_category_is_the_piece_trimesh_built(monkeypatch):
    ours = [furniture.build_furniture(c, np.random.default_rng(i)) for i, c in enumerate(furniture.CATEGORIES)]
    _trimesh_primitives(monkeypatch)
    theirs = [furniture.build_furniture(c, np.random.default_rng(i)) for i, c in enumerate(furniture.CATEGORIES)]
    for a, b in zip(ours, theirs):
        assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces), a.category
        assert np.array_equal(a.part_of, b.part_of) and np.array_equal(a.colors, b.colors), a.category


def test_building_the_demo_room_does_not_import_trimesh():
    code = ("import sys; from ssomotion.scene import Scene; from ssomotion.scene.rooms import demo_room; "
            "demo_room(); print(sorted(m for m in ('trimesh', 'networkx', 'scipy') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
