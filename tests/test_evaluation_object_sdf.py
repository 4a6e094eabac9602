"""The interaction object's own signed distance."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from ssomotion.errors import ValueRangeError
from ssomotion.evaluation.scenes import single_object_room
from ssomotion.evaluation.object_sdf import ObjectSDF, ObjectSDFCache, object_mesh


def test_box_is_exact_inside_and_positive_outside():
    b = trimesh.creation.box(bounds=[[0, 0, 0], [1.0, 2.0, 0.5]])
    sdf = ObjectSDF.from_mesh(b.vertices, b.faces)
    pts = np.array([[0.5, 1.0, 0.45], [0.02, 1.0, 0.25], [0.5, 1.0, 0.25], [0.5, 1.0, 0.6], [3.0, 1.0, 0.25], [1.3, 2.4, 0.25]])
    d = sdf(pts)
    assert d[:3] == pytest.approx([-0.05, -0.02, -0.25])
    assert d[3] == pytest.approx(0.1) and d[4] == pytest.approx(2.0) and d[5] == pytest.approx(0.5)
    assert sdf(pts.reshape(2, 3, 3)).shape == (2, 3)


def test_union_of_parts_and_non_convex_part():
    a = trimesh.creation.box(bounds=[[0, 0, 0], [1, 1, 1]])
    c = trimesh.creation.cylinder(radius=0.2, height=1.0, sections=32)
    c.apply_translation([3, 0, 0.5])
    m = trimesh.util.concatenate([a, c])
    sdf = ObjectSDF.from_mesh(m.vertices, m.faces)
    assert [p.kind for p in sdf.parts] == ["convex", "convex"]
    assert sdf(np.array([[0.5, 0.5, 0.9], [3.0, 0.0, 0.5], [2.0, 0.0, 0.5]])) == pytest.approx([-0.1, -0.2 * np.cos(np.pi / 32), 0.8], rel=1e-6)
    # an L-shaped closed solid is not convex: exact trimesh distances
    outline = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], float)
    l_shape = trimesh.creation.extrude_triangulation(outline, np.array([[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 5]]), 1.0)
    sdf_l = ObjectSDF.from_mesh(l_shape.vertices, l_shape.faces)
    assert [p.kind for p in sdf_l.parts] == ["mesh"]
    assert sdf_l(np.array([[0.5, 1.5, 0.5], [1.5, 1.5, 0.5]])) == pytest.approx([-0.5, 0.5], abs=1e-6)


def test_open_surface_falls_back_to_a_grid():
    b = trimesh.creation.box(bounds=[[0, 0, 0], [0.4, 0.4, 0.4]])
    faces = b.faces[b.face_normals[:, 2] > -0.5]  # open at the bottom, like a scanned object
    sdf = ObjectSDF.from_mesh(b.vertices, faces, pitch=0.01)
    assert [p.kind for p in sdf.parts] == ["grid"]
    d = sdf(np.array([[0.2, 0.2, 0.2], [0.2, 0.2, 0.385], [0.2, 0.2, 0.415], [0.2, 0.2, 1.0]]))
    assert d[:3] == pytest.approx([-0.2, -0.015, 0.015], abs=0.006)  # within a voxel of the truth
    assert d[3] > 0.5  # outside the grid: a lower bound of the distance


def test_scene_object_and_cache():
    scene = single_object_room("chair", 1)
    v, f = object_mesh(scene, 1)
    assert len(f) and v[:, 2].min() >= -1e-9
    cache = ObjectSDFCache()
    sdf = cache.get(scene, 1)
    assert cache.get(scene, 1) is sdf and len(cache) == 1
    seat = next(s for s in scene.objects[0].surfaces if s["kind"] == "seat")
    c = np.asarray(seat["polygon"]).mean(0)
    d = sdf(np.array([[c[0], c[1], seat["height"] - 0.01], [c[0], c[1], seat["height"] + 0.05], [c[0] + 3, c[1], 0.2]]))
    assert d[0] == pytest.approx(-0.01, abs=1e-6) and d[1] > 0.04 and d[2] > 1.0
    with pytest.raises(ValueRangeError):
        object_mesh(scene, 99)


def test_labelled_faces_in_a_box_isolate_an_object_of_a_scene_without_instances():
    """A scan with labels but no instances: the faces of one label inside an SSO object's
    box are that object, and their SDF is negative inside it like the object's own."""
    from ssomotion.evaluation.object_sdf import ObjectSDF, labelled_mesh_in_box
    from ssomotion.errors import ValueRangeError
    from ssomotion.scene.rooms import demo_room

    scene = demo_room()
    chair = next(o for o in scene.objects if o.category == "chair")
    label = scene.vocabulary.id_of("chair")
    v, f = labelled_mesh_in_box(scene, label, np.asarray(chair.bbox))
    own_v, own_f = object_mesh(scene, chair.instance)
    assert len(f) == len(own_f) and np.allclose(np.sort(v, axis=0), np.sort(own_v, axis=0))  # exactly that chair
    seat = np.asarray(chair.surfaces[0]["polygon"], float).mean(0)
    inside = np.array([[seat[0], seat[1], chair.surfaces[0]["height"] - 0.02]])
    assert ObjectSDF.from_mesh(v, f)(inside)[0] < 0
    with pytest.raises(ValueRangeError, match="no faces labelled"):
        labelled_mesh_in_box(scene, label, np.array([[9.0, 9.0, 0.0], [9.5, 9.5, 1.0]]))
