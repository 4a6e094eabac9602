"""Scene loaders: PROX, PROX-E, Replica, generic meshes, our own format, and bad input."""

from __future__ import annotations

import json
import logging
import tempfile
from pathlib import Path

import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from ssomotion.errors import InputFileError, ValueRangeError
from ssomotion.scene import Scene, SceneObject, detect_format, load_scene, save_scene
from ssomotion.scene.loaders import GREY, sidecar_path
from ssomotion.scene.plyio import PlyList, read_ply, triangulate
from ssomotion.semantics.vocab import GLOBAL, MPCAT40, NYU40, to_global
from fixtures_scenes import (OBJ_FACES, OBJ_VERTICES, PROX_COLORS, PROX_FACES, PROX_MPCAT, PROX_VERTICES, REPLICA_INFO,
                                   REPLICA_QUADS, REPLICA_VERTICES, prox_root, replica_colors, replica_mesh,  # noqa: F401
                                   rgb_props, write_ascii_ply, write_binary_ply, write_json, write_obj, write_prox,
                                   write_replica, xyz_props)

G = GLOBAL.index
MPCAT_TO_GLOBAL = to_global(MPCAT40)


def assert_one_line(err: pytest.ExceptionInfo, *fragments: str) -> None:
    msg = str(err.value)
    assert "\n" not in msg
    for f in fragments:
        assert f in msg, f"{f!r} not in {msg!r}"


# =========================================================================== PLY reader
class TestPlyReader:
    def test_binary_and_ascii_read_the_same_values(self, tmp_path):
        props = xyz_props(PROX_VERTICES) + rgb_props(PROX_COLORS)
        b = read_ply(write_binary_ply(tmp_path / "b.ply", props, PROX_FACES))
        a = read_ply(write_ascii_ply(tmp_path / "a.ply", props, PROX_FACES))
        for ply in (a, b):
            assert ply.elements["vertex"]["x"].dtype == np.float32
            np.testing.assert_array_equal(ply.elements["vertex"]["z"], PROX_VERTICES[:, 2].astype(np.float32))
            assert ply.elements["vertex"]["red"].dtype == np.uint8
            np.testing.assert_array_equal(ply.elements["vertex"]["green"], PROX_COLORS[:, 1])
            np.testing.assert_array_equal(ply.elements["face"]["vertex_indices"].rectangular(), PROX_FACES)

    def test_big_endian(self, tmp_path):
        ply = read_ply(write_binary_ply(tmp_path / "be.ply", xyz_props(PROX_VERTICES, "double"), PROX_FACES, endian=">"))
        np.testing.assert_array_equal(ply.elements["vertex"]["y"], PROX_VERTICES[:, 1])
        np.testing.assert_array_equal(ply.elements["face"]["vertex_indices"].rectangular(), PROX_FACES)

    @settings(max_examples=30, deadline=None)
    @given(st.lists(st.lists(st.integers(0, 11), min_size=3, max_size=6), min_size=1, max_size=12), st.booleans())
    def test_mixed_polygon_lists_round_trip(self, polys, binary):
        """The record-by-record fallback (lists of varying length) reads every list and the
        per-face property after it; triangulation yields sum(n - 2) fan triangles."""
        ids = list(range(100, 100 + len(polys)))
        with tempfile.TemporaryDirectory() as d:
            writer = write_binary_ply if binary else write_ascii_ply
            path = writer(Path(d) / "m.ply", xyz_props(REPLICA_VERTICES), polys, [("object_id", "int", ids)])
            face = read_ply(path).elements["face"]
        lists = face["vertex_indices"]
        np.testing.assert_array_equal(lists.counts, [len(p) for p in polys])
        np.testing.assert_array_equal(lists.values, [i for p in polys for i in p])
        np.testing.assert_array_equal(face["object_id"], ids)
        tris, src = triangulate(lists)
        assert len(tris) == sum(len(p) - 2 for p in polys)
        for t, s in zip(tris.tolist(), src.tolist()):
            p = polys[s]
            assert t[0] == p[0] and any(t[1:] == p[k:k + 2] for k in range(1, len(p) - 1))

    def test_quad_split(self):
        tris, src = triangulate(PlyList.from_rows(np.array([[0, 1, 2, 3], [4, 5, 6, 7]])))
        np.testing.assert_array_equal(tris, [[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
        np.testing.assert_array_equal(src, [0, 0, 1, 1])


# =========================================================================== PROX / PROX-E
class TestProx:
    @pytest.mark.parametrize("binary", [True, False])
    def test_plain_scene_takes_labels_from_semantics(self, tmp_path, binary):
        root = write_prox(tmp_path / "prox", binary=binary)
        path = root / "scenes" / "MPH16.ply"
        assert detect_format(path) == "prox"
        scene = load_scene(path)
        assert scene.name == "MPH16"
        np.testing.assert_allclose(scene.vertices, PROX_VERTICES)
        np.testing.assert_array_equal(scene.faces, PROX_FACES)
        np.testing.assert_array_equal(scene.colors, PROX_COLORS)
        assert scene.labels.tolist() == [G["floor"], G["chair"], G["sofa"], G["table"], G["unlabeled"], G["unlabeled"]]
        assert scene.face_labels is None and scene.instance_ids is None and scene.vocabulary is GLOBAL

    def test_plain_scene_without_semantics_is_unknown_with_warning(self, tmp_path, caplog):
        root = write_prox(tmp_path / "prox", semantics=False)
        with caplog.at_level(logging.WARNING):
            scene = load_scene(root / "scenes" / "MPH16.ply")
        assert (scene.labels == GLOBAL.unknown_id).all() and GLOBAL.unknown_id == 136
        assert "MPH16_withlabels.ply" in caplog.text and "unknown" in caplog.text

    def test_semantics_file_uses_red_channel_and_plain_colours(self, prox_root):
        path = prox_root / "scenes_semantics" / "MPH16_withlabels.ply"
        assert detect_format(path) == "prox-e"
        scene = load_scene(path)
        assert scene.name == "MPH16"
        np.testing.assert_array_equal(scene.labels, MPCAT_TO_GLOBAL[PROX_MPCAT])
        assert scene.labels[1] == G["chair"] == 5  # mpcat40 chair 3 -> global 5 (nyu40 numbering)
        np.testing.assert_array_equal(scene.colors, PROX_COLORS)

    def test_semantics_alone_is_grey(self, tmp_path):
        root = write_prox(tmp_path / "prox", plain=False)
        scene = load_scene(root / "scenes_semantics" / "MPH16_withlabels.ply")
        assert (scene.colors == GREY).all()
        assert scene.labels[2] == G["sofa"]

    def test_prox_e_format_forced_on_any_file(self, tmp_path):
        sem_rgb = np.array([[5 * 17, 0, 0]] * 6)  # ceiling
        path = write_binary_ply(tmp_path / "room.ply", xyz_props(PROX_VERTICES) + rgb_props(sem_rgb), PROX_FACES)
        assert detect_format(path) == "mesh"
        assert (load_scene(path, format="prox-e").labels == G["ceiling"]).all()

    def test_semantics_with_other_vertex_count_is_an_error(self, prox_root):
        write_ascii_ply(prox_root / "scenes_semantics" / "MPH16_withlabels.ply", xyz_props(PROX_VERTICES[:4]) + rgb_props(PROX_COLORS[:4]),
                        [[0, 1, 2]])
        with pytest.raises(InputFileError) as e:
            load_scene(prox_root / "scenes" / "MPH16.ply")
        assert_one_line(e, "MPH16_withlabels.ply", "4 vertices", "6")


# =========================================================================== Replica
class TestReplica:
    def test_quads_split_with_object_labels(self, replica_mesh):
        assert detect_format(replica_mesh) == "replica"
        scene = load_scene(replica_mesh)
        assert scene.name == "room_0"
        assert len(scene.faces) == 2 * len(REPLICA_QUADS) == 8
        np.testing.assert_array_equal(scene.faces[:2], [[0, 1, 2], [0, 2, 3]])
        np.testing.assert_array_equal(scene.faces[6:], [[3, 2, 6], [3, 6, 7]])
        assert scene.instance_ids.tolist() == [0, 0, 1, 1, 1, 1, 2, 2]
        assert scene.face_labels.tolist() == [G["wall"]] * 2 + [G["chair"]] * 4 + [0, 0]
        assert scene.labels is None
        np.testing.assert_array_equal(scene.colors, replica_colors())
        np.testing.assert_array_equal(scene.vertices, REPLICA_VERTICES)

    def test_objects_with_face_bboxes(self, replica_mesh):
        objs = {o.instance: o for o in load_scene(replica_mesh).objects}
        assert sorted(objs) == [0, 1, 2]
        assert (objs[1].category, objs[1].label) == ("chair", G["chair"])
        np.testing.assert_array_equal(objs[1].bbox, [[2, 0, 1], [5, 1, 2]])
        np.testing.assert_array_equal(objs[0].bbox, [[0, 0, 0], [1, 1, 0]])
        np.testing.assert_array_equal(objs[2].bbox, [[0, 1, 0], [3, 1, 1]])
        assert objs[2].label == 0  # id_to_label -1 -> void

    def test_folder_and_triangles_and_replica_only_names(self, tmp_path):
        info = json.loads(json.dumps(REPLICA_INFO))
        info["classes"][2]["name"] = "base-cabinet"
        info["id_to_label"][2] = 33
        faces = [[0, 1, 2], [0, 2, 3], *REPLICA_QUADS[1:]]  # a mixed tri/quad file: the fallback path
        write_replica(tmp_path / "office_1", faces=faces, object_ids=[0, 0, 1, 1, 2], info=info)
        folder = tmp_path / "office_1"
        assert detect_format(folder) == "replica"
        scene = load_scene(folder)
        assert len(scene.faces) == 8
        assert scene.face_labels.tolist() == [G["wall"]] * 2 + [G["chair"]] * 4 + [G["base-cabinet"]] * 2
        assert G["base-cabinet"] > 41  # a Replica-only class

    def test_negative_object_id_faces_are_void_without_instance(self, tmp_path):
        mesh = write_replica(tmp_path / "r", object_ids=[0, -1, 1, 1])
        scene = load_scene(mesh)
        assert scene.instance_ids.tolist()[2:4] == [-1, -1]
        assert scene.face_labels.tolist()[2:4] == [0, 0]

    def test_without_info_json_warns(self, tmp_path, caplog):
        mesh = write_replica(tmp_path / "r", info=None)
        with caplog.at_level(logging.WARNING):
            scene = load_scene(mesh)
        assert (scene.face_labels == GLOBAL.unknown_id).all() and scene.objects == ()
        assert "info_semantic.json" in caplog.text

    @pytest.mark.parametrize("edit, fragment", [
        (lambda i: i.update(id_to_label=[93, 20]), "id_to_label has 2 entries"),
        (lambda i: i["objects"].pop(2), "object id 2"),
        (lambda i: i["objects"][0].update(class_id=999), "class_id 999"),
        (lambda i: i.update(id_to_label=[93, 21, -1]), "class 21"),
        (lambda i: i.pop("classes"), "'classes'"),
    ])
    def test_info_json_mismatch_is_one_line_naming_the_json(self, tmp_path, edit, fragment):
        info = json.loads(json.dumps(REPLICA_INFO))
        edit(info)
        mesh = write_replica(tmp_path / "r", info=info)
        with pytest.raises(InputFileError) as e:
            load_scene(mesh)
        assert_one_line(e, "info_semantic.json", fragment)

    def test_faces_without_object_id(self, tmp_path):
        path = write_binary_ply(tmp_path / "s" / "habitat" / "mesh_semantic.ply", xyz_props(REPLICA_VERTICES), REPLICA_QUADS)
        with pytest.raises(InputFileError) as e:
            load_scene(path)
        assert_one_line(e, "mesh_semantic.ply", "object_id")


# =========================================================================== generic meshes
class TestGenericMesh:
    def test_obj_with_vertex_ids_in_mpcat40(self, tmp_path):
        path = write_obj(tmp_path / "room.obj")
        labels = write_json(tmp_path / "room.labels.json", {"vocabulary": "mpcat40", "vertex_labels": [1, 2, 3, 10]})
        assert detect_format(path) == "mesh"
        scene = load_scene(path, labels=labels)
        np.testing.assert_array_equal(scene.vertices, OBJ_VERTICES)
        np.testing.assert_array_equal(scene.faces, OBJ_FACES)
        assert scene.labels.tolist() == [G["wall"], G["floor"], G["chair"], G["sofa"]] == [1, 2, 5, 6]
        assert (scene.colors == GREY).all()

    def test_face_label_names_and_nyu40_default_global(self, tmp_path):
        path = write_obj(tmp_path / "room.obj")
        names = write_json(tmp_path / "n.json", {"face_label_names": ["Tv Monitor", "base-cabinet"]})
        assert load_scene(path, labels=names).face_labels.tolist() == [G["tv_monitor"], G["base-cabinet"]]
        ids = write_json(tmp_path / "i.json", {"face_labels": [G["unknown"], 3]})
        assert load_scene(path, labels=ids).face_labels.tolist() == [136, 3]
        nyu = write_json(tmp_path / "y.json", {"vocabulary": "nyu40", "vertex_labels": [40, 39, 0, 1]})
        assert load_scene(path, labels=nyu).labels.tolist() == [G[NYU40.names[40]], G[NYU40.names[39]], 0, 1]

    def test_unknown_names_become_unknown(self, tmp_path):
        path = write_obj(tmp_path / "room.obj")
        names = write_json(tmp_path / "n.json", {"vertex_label_names": ["wall", "flux capacitor", "wall", "floor"]})
        assert load_scene(path, labels=names).labels.tolist() == [1, GLOBAL.unknown_id, 1, 2]

    def test_no_labels_warns_and_is_unknown(self, tmp_path, caplog):
        path = write_obj(tmp_path / "room.obj")
        with caplog.at_level(logging.WARNING):
            scene = load_scene(path)
        assert (scene.labels == GLOBAL.unknown_id).all()
        assert "room.obj" in caplog.text and "unknown" in caplog.text

    def test_glb_geometries_are_concatenated_with_transforms_and_colours(self, tmp_path):
        a = trimesh.creation.box(extents=(1, 1, 1))
        a.visual.vertex_colors = [255, 0, 0, 255]
        b = trimesh.creation.box(extents=(1, 1, 1))
        b.visual.vertex_colors = [0, 0, 255, 255]
        sc = trimesh.Scene()
        sc.add_geometry(a, node_name="a", geom_name="a")
        sc.add_geometry(b, node_name="b", geom_name="b", transform=trimesh.transformations.translation_matrix([3, 0, 0]))
        path = tmp_path / "two.glb"
        sc.export(path)
        assert detect_format(path) == "mesh"
        scene = load_scene(path)
        assert len(scene.vertices) == 16 and len(scene.faces) == 24
        np.testing.assert_allclose(scene.bounds, [[-0.5, -0.5, -0.5], [3.5, 0.5, 0.5]])
        red = (scene.colors == [255, 0, 0]).all(axis=1)
        blue = (scene.colors == [0, 0, 255]).all(axis=1)
        assert red.sum() == 8 and blue.sum() == 8
        assert (scene.vertices[blue, 0] > 2).all() and (scene.vertices[red, 0] < 1).all()

    def test_ply_vertex_colours_via_trimesh(self, tmp_path):
        path = write_binary_ply(tmp_path / "colored.ply", xyz_props(PROX_VERTICES) + rgb_props(PROX_COLORS), PROX_FACES)
        np.testing.assert_array_equal(load_scene(path, format="mesh").colors, PROX_COLORS)


# =========================================================================== our own format
def assert_same_scene(a: Scene, b: Scene) -> None:
    assert a.name == b.name and a.source == b.source and a.meta == b.meta and a.vocabulary is b.vocabulary
    np.testing.assert_array_equal(a.vertices, b.vertices)
    assert b.vertices.dtype == np.float64
    np.testing.assert_array_equal(a.faces, b.faces)
    np.testing.assert_array_equal(a.colors, b.colors)
    for field in ("labels", "face_labels", "instance_ids"):
        x, y = getattr(a, field), getattr(b, field)
        assert (x is None) == (y is None), field
        if x is not None:
            np.testing.assert_array_equal(x, y)
    assert len(a.objects) == len(b.objects)
    for oa, ob in zip(a.objects, b.objects):
        assert (oa.instance, oa.category, oa.label, oa.yaw, oa.surfaces) == (ob.instance, ob.category, ob.label, ob.yaw, ob.surfaces)
        np.testing.assert_array_equal(oa.bbox, ob.bbox)


class TestNativeFormat:
    def test_prox_round_trip(self, prox_root, tmp_path):
        scene = load_scene(prox_root / "scenes" / "MPH16.ply")
        out = save_scene(scene, tmp_path / "out" / "mph16.ply")
        assert sidecar_path(out) == tmp_path / "out" / "mph16.objects.json" and sidecar_path(out).is_file()
        assert detect_format(out) == "ssomotion"
        assert_same_scene(scene, load_scene(out))

    def test_replica_round_trip_keeps_face_labels_and_objects(self, replica_mesh, tmp_path):
        scene = load_scene(replica_mesh)
        out = save_scene(scene, tmp_path / "room_0.ply")
        back = load_scene(out)
        assert_same_scene(scene, back)
        assert back.object(1).category == "chair"
        face = read_ply(out).elements["face"]
        assert sorted(face) == ["instance", "label", "vertex_indices"]
        vertex = read_ply(out).elements["vertex"]
        assert list(vertex) == ["x", "y", "z", "red", "green", "blue", "label", "instance"]
        assert (vertex["instance"] == -1).all()

    def test_without_sidecar(self, prox_root, tmp_path):
        scene = load_scene(prox_root / "scenes" / "MPH16.ply")
        out = save_scene(scene, tmp_path / "x.ply")
        sidecar_path(out).unlink()
        back = load_scene(out)
        np.testing.assert_array_equal(back.labels, scene.labels)
        assert back.name == "x" and back.instance_ids is None and back.objects == ()

    def test_save_is_atomic(self, prox_root, tmp_path):
        scene = load_scene(prox_root / "scenes" / "MPH16.ply")
        out = save_scene(scene, tmp_path / "x.ply")
        before = (out.read_bytes(), sidecar_path(out).read_bytes())
        bad = Scene(name="bad", vertices=scene.vertices, faces=scene.faces, colors=scene.colors, labels=scene.labels,
                    meta={"not json": object()})
        with pytest.raises(ValueRangeError):
            save_scene(bad, out)
        assert (out.read_bytes(), sidecar_path(out).read_bytes()) == before
        assert sorted(p.name for p in tmp_path.iterdir()) == ["prox", "x.objects.json", "x.ply"]

    def test_vocabulary_hash_mismatch(self, prox_root, tmp_path):
        out = save_scene(load_scene(prox_root / "scenes" / "MPH16.ply"), tmp_path / "x.ply")
        side = json.loads(sidecar_path(out).read_text())
        side["vocabulary_hash"] = "0123456789abcdef"
        sidecar_path(out).write_text(json.dumps(side))
        with pytest.raises(InputFileError) as e:
            load_scene(out)
        assert_one_line(e, "x.objects.json", "0123456789abcdef")

    def test_foreign_ply_with_label_property(self, tmp_path):
        props = xyz_props(PROX_VERTICES) + rgb_props(PROX_COLORS) + [("label", "int", [1, 2, 3, 4, 5, 136]),
                                                                    ("instance", "int", [-1, -1, 7, 7, 8, -1])]
        path = write_binary_ply(tmp_path / "scenes" / "foreign.ply", props, PROX_FACES)
        assert detect_format(path) == "ssomotion"
        scene = load_scene(path)
        assert scene.labels.tolist() == [1, 2, 3, 4, 5, 136]
        assert scene.instance_ids.tolist() == [-1, -1, 7, 7, 8, -1]
        np.testing.assert_array_equal(scene.colors, PROX_COLORS)
        assert scene.name == "foreign" and scene.objects == ()

    def test_saved_withlabels_name_is_still_ours(self, prox_root, tmp_path):
        scene = load_scene(prox_root / "scenes" / "MPH16.ply")
        out = save_scene(scene, tmp_path / "scenes_semantics" / "MPH16_withlabels.ply")
        assert detect_format(out) == "ssomotion"
        assert_same_scene(scene, load_scene(out))

    @settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(st.data())
    def test_random_scenes_round_trip(self, data):
        n_v = data.draw(st.integers(3, 20))
        n_f = data.draw(st.integers(1, 25))
        coord = st.floats(-1e4, 1e4, allow_nan=False, allow_infinity=False)
        vertices = np.array(data.draw(st.lists(st.tuples(coord, coord, coord), min_size=n_v, max_size=n_v)), dtype=np.float64)
        faces = np.array(data.draw(st.lists(st.tuples(*[st.integers(0, n_v - 1)] * 3), min_size=n_f, max_size=n_f)), dtype=np.int64)
        colors = np.array(data.draw(st.lists(st.tuples(*[st.integers(0, 255)] * 3), min_size=n_v, max_size=n_v)), dtype=np.uint8)
        per_face = data.draw(st.booleans())
        ids = st.integers(0, len(GLOBAL) - 1)
        lab = np.array(data.draw(st.lists(ids, min_size=n_f if per_face else n_v, max_size=n_f if per_face else n_v)), np.int32)
        inst_domain = data.draw(st.sampled_from([None, "vertex", "face"]))
        n_inst = {"vertex": n_v, "face": n_f}.get(inst_domain, 0)
        inst = np.array(data.draw(st.lists(st.integers(-1, 5), min_size=n_inst, max_size=n_inst)), np.int32) if inst_domain else None
        objects = tuple(
            SceneObject(instance=i, category=data.draw(st.text(min_size=1, max_size=8)), label=data.draw(ids),
                        bbox=np.sort(np.array(data.draw(st.lists(coord, min_size=6, max_size=6))).reshape(2, 3), axis=0),
                        yaw=data.draw(st.floats(-3.14, 3.14)),
                        surfaces=({"kind": "seat", "height": 0.45, "polygon": [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]], "front": [0.0, 1.0]},))
            for i in range(data.draw(st.integers(0, 3))))
        scene = Scene(name=data.draw(st.text(min_size=1, max_size=10)), vertices=vertices, faces=faces, colors=colors,
                      labels=None if per_face else lab, face_labels=lab if per_face else None, instance_ids=inst,
                      objects=objects, source="hypothesis", meta={"seed": 3, "kind": "random"})
        # (V,) instances of a per-face scene with V == F are ambiguous: save_scene takes them as per face
        assume(not (inst_domain == "vertex" and n_v == n_f and per_face))
        with tempfile.TemporaryDirectory() as d:
            back = load_scene(save_scene(scene, Path(d) / "s.ply"))
        assert_same_scene(scene, back)


# =========================================================================== detection / SSO
def test_sso_files_are_detected_and_refused(tmp_path):
    occ = tmp_path / "compact_occ.npy"
    np.save(occ, np.zeros((1, 8), np.int32))
    npz = tmp_path / "room.sso.npz"
    np.savez(npz, a=np.zeros(1))
    assert detect_format(occ) == detect_format(npz) == detect_format(tmp_path) == "sso"
    for p in (occ, npz):
        with pytest.raises(InputFileError) as e:
            load_scene(p)
        assert_one_line(e, p.name, "occupancy")


def test_unknown_folder_and_suffix(tmp_path):
    (tmp_path / "x.fbx").write_text("nope")
    with pytest.raises(InputFileError) as e:
        detect_format(tmp_path / "x.fbx")
    assert_one_line(e, "x.fbx", ".fbx")
    with pytest.raises(InputFileError) as e:
        load_scene(tmp_path)
    assert_one_line(e, "is a folder")


# =========================================================================== bad input
class TestBadInput:
    def test_missing_file(self, tmp_path):
        with pytest.raises(InputFileError) as e:
            load_scene(tmp_path / "nope.ply")
        assert_one_line(e, "nope.ply", "not found")

    def test_missing_labels_file(self, tmp_path):
        with pytest.raises(InputFileError) as e:
            load_scene(write_obj(tmp_path / "m.obj"), labels=tmp_path / "nope.json")
        assert_one_line(e, "nope.json", "not found")

    def test_unknown_format_string(self, prox_root):
        with pytest.raises(InputFileError) as e:
            load_scene(prox_root / "scenes" / "MPH16.ply", format="fbx")
        assert_one_line(e, "MPH16.ply", "'fbx'", "prox-e")

    def test_labels_for_a_non_mesh_format(self, prox_root, tmp_path):
        labels = write_json(tmp_path / "l.json", {"vertex_labels": [0] * 6})
        with pytest.raises(InputFileError) as e:
            load_scene(prox_root / "scenes" / "MPH16.ply", labels=labels)
        assert_one_line(e, "l.json", "'prox'")

    @pytest.mark.parametrize("cut", [5, 40, 90])
    def test_truncated_binary_ply(self, prox_root, cut):
        path = prox_root / "scenes" / "MPH16.ply"
        data = path.read_bytes()
        path.write_bytes(data[:-cut])
        with pytest.raises(InputFileError) as e:
            load_scene(path)
        assert_one_line(e, "MPH16.ply", "truncated", "declares")

    def test_truncated_binary_vertex_block(self, prox_root):
        path = prox_root / "scenes" / "MPH16.ply"
        data = path.read_bytes()
        path.write_bytes(data[:data.index(b"end_header") + 11 + 20])
        with pytest.raises(InputFileError) as e:
            load_scene(path)
        assert_one_line(e, "truncated", "6 'vertex' records")

    def test_truncated_ascii_ply(self, prox_root):
        path = prox_root / "scenes_semantics" / "MPH16_withlabels.ply"
        path.write_text("\n".join(path.read_text().splitlines()[:-2]) + "\n")
        with pytest.raises(InputFileError) as e:
            load_scene(path)
        assert_one_line(e, "MPH16_withlabels.ply", "truncated", "4 'face' records")

    @pytest.mark.parametrize("content, fragment", [
        (b"PK\x03\x04 not a ply", "not a PLY"),
        (b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n", "end_header"),
        (b"ply\nformat binary_middle_endian 1.0\nend_header\n", "format"),
        (b"ply\nformat ascii 1.0\nelement vertex 1\nproperty quaternion x\nend_header\n1\n", "quaternion"),
        (b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n"
         b"element face 1\nproperty list uchar int vertex_indices\nend_header\n0 zero 0\n3 0 0 0\n", "non-numeric"),
    ])
    def test_corrupt_ply(self, tmp_path, content, fragment):
        path = tmp_path / "scenes" / "bad.ply"
        path.parent.mkdir()
        path.write_bytes(content)
        with pytest.raises(InputFileError) as e:
            load_scene(path)
        assert_one_line(e, "bad.ply", fragment)

    def test_ply_without_faces(self, tmp_path):
        path = write_binary_ply(tmp_path / "scenes" / "cloud.ply", xyz_props(PROX_VERTICES) + rgb_props(PROX_COLORS), [])
        with pytest.raises(InputFileError) as e:
            load_scene(path)
        assert_one_line(e, "cloud.ply", "no faces")
        path = write_binary_ply(tmp_path / "scenes" / "cloud2.ply", xyz_props(PROX_VERTICES), None)
        with pytest.raises(InputFileError) as e:
            load_scene(path)
        assert_one_line(e, "cloud2.ply", "no faces")

    def test_obj_without_faces(self, tmp_path):
        path = write_obj(tmp_path / "cloud.obj", faces=[])
        with pytest.raises(InputFileError) as e:
            load_scene(path)
        assert_one_line(e, "cloud.obj", "no faces")

    def test_nan_vertices(self, tmp_path):
        v = PROX_VERTICES.copy()
        v[3, 1] = np.nan
        for path in (write_ascii_ply(tmp_path / "scenes" / "nan.ply", xyz_props(v), PROX_FACES),
                     write_binary_ply(tmp_path / "nan_replica" / "habitat" / "mesh_semantic.ply", xyz_props(v), PROX_FACES,
                                      [("object_id", "int", [0] * 4)]),
                     write_obj(tmp_path / "nan.obj", vertices=v, faces=PROX_FACES)):
            with pytest.raises(InputFileError) as e:
                load_scene(path)
            assert_one_line(e, path.name, "NaN", "vertex 3")

    def test_face_index_out_of_range(self, tmp_path):
        path = write_binary_ply(tmp_path / "scenes" / "x.ply", xyz_props(PROX_VERTICES), [[0, 1, 99]])
        with pytest.raises(InputFileError) as e:
            load_scene(path)
        assert_one_line(e, "x.ply", "out of range")

    @pytest.mark.parametrize("doc, fragment", [
        ({"vocabulary": "mpcat40", "vertex_labels": [1, 2, 42, 0]}, "beyond the mpcat40"),
        ({"vertex_labels": [1, 2, 137, 0]}, "beyond the global"),
        ({"vertex_labels": [1, -1, 0, 0]}, "[-1, 1]"),
        ({"vertex_labels": [1, 2, 3]}, "3 entries; the mesh has 4 vertices"),
        ({"face_labels": [1, 2, 3]}, "3 entries; the mesh has 2 faces"),
        ({"vertex_labels": [1.5, 2, 3, 4]}, "integer"),
        ({"vertex_labels": [1, 2, 3, 4], "face_labels": [1, 2]}, "exactly one"),
        ({"labels": [1, 2, 3, 4]}, "exactly one"),
        ({"vocabulary": "coco", "vertex_labels": [1, 2, 3, 4]}, "coco"),
        ({"vertex_label_names": ["wall", 3, "floor", "x"]}, "strings"),
    ])
    def test_bad_labels_json(self, tmp_path, doc, fragment):
        path = write_obj(tmp_path / "m.obj")
        labels = write_json(tmp_path / "m.labels.json", doc)
        with pytest.raises(InputFileError) as e:
            load_scene(path, labels=labels)
        assert_one_line(e, "m.labels.json", fragment)

    def test_labels_json_not_json(self, tmp_path):
        (tmp_path / "l.json").write_text("{vertex_labels: [1,")
        with pytest.raises(InputFileError) as e:
            load_scene(write_obj(tmp_path / "m.obj"), labels=tmp_path / "l.json")
        assert_one_line(e, "l.json", "not valid JSON")

    def test_corrupt_mesh_for_trimesh(self, tmp_path):
        path = tmp_path / "broken.glb"
        path.write_bytes(b"glTF\x02\x00\x00\x00garbage")
        with pytest.raises(InputFileError) as e:
            load_scene(path)
        assert_one_line(e, "broken.glb")
