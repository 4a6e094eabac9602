"""Fixture writers for the scene-loader tests: small files in exactly the datasets' layouts.

The PLY writers here are deliberately independent of :mod:`ssomotion.scene.plyio` (they
pack records with :mod:`struct` or format ascii lines by hand), so a reader bug cannot be
mirrored by a writer bug.
"""

from __future__ import annotations

import json
import struct
from pathlib import Path
from typing import Sequence

import numpy as np
import pytest

_STRUCT = {"char": "b", "uchar": "B", "short": "h", "ushort": "H", "int": "i", "uint": "I", "float": "f", "double": "d"}

# --------------------------------------------------------------------------- PLY writers
Prop = tuple[str, str, Sequence]  # (name, ply type, one value per record)


def _header(fmt: str, n_vertices: int, vertex_props: Sequence[Prop], n_faces: int | None,
            face_props: Sequence[Prop], index_type: str = "int") -> str:
    lines = ["ply", f"format {fmt} 1.0", "comment written by tests/fixtures_scenes.py", f"element vertex {n_vertices}"]
    lines += [f"property {t} {n}" for n, t, _ in vertex_props]
    if n_faces is not None:
        lines += [f"element face {n_faces}", f"property list uchar {index_type} vertex_indices"]
        lines += [f"property {t} {n}" for n, t, _ in face_props]
    return "\n".join(lines + ["end_header"]) + "\n"


def write_binary_ply(path: Path, vertex_props: Sequence[Prop], faces: Sequence[Sequence[int]] | None,
                     face_props: Sequence[Prop] = (), endian: str = "<") -> Path:
    """A binary PLY: ``vertex_props`` per vertex, then per face its index list and ``face_props``."""
    fmt = "binary_little_endian" if endian == "<" else "binary_big_endian"
    n_v = len(vertex_props[0][2])
    body = bytearray()
    for i in range(n_v):
        for _, t, vals in vertex_props:
            body += struct.pack(endian + _STRUCT[t], vals[i])
    if faces is not None:
        for j, face in enumerate(faces):
            body += struct.pack(f"{endian}B{len(face)}i", len(face), *face)
            for _, t, vals in face_props:
                body += struct.pack(endian + _STRUCT[t], vals[j])
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(_header(fmt, n_v, vertex_props, None if faces is None else len(faces), face_props).encode() + bytes(body))
    return path


def write_ascii_ply(path: Path, vertex_props: Sequence[Prop], faces: Sequence[Sequence[int]] | None,
                    face_props: Sequence[Prop] = ()) -> Path:
    """An ascii PLY with the same layout as :func:`write_binary_ply`."""
    n_v = len(vertex_props[0][2])
    lines = [" ".join(repr(vals[i]) if t in ("float", "double") else str(vals[i]) for _, t, vals in vertex_props)
             for i in range(n_v)]
    for j, face in enumerate(faces or ()):
        lines.append(" ".join([str(len(face)), *map(str, face), *(str(vals[j]) for _, _, vals in face_props)]))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(_header("ascii", n_v, vertex_props, None if faces is None else len(faces), face_props) + "\n".join(lines) + "\n")
    return path


def xyz_props(vertices: np.ndarray, t: str = "float") -> list[Prop]:
    v = np.asarray(vertices, dtype=float)
    return [("x", t, v[:, 0].tolist()), ("y", t, v[:, 1].tolist()), ("z", t, v[:, 2].tolist())]


def rgb_props(colors: np.ndarray) -> list[Prop]:
    c = np.asarray(colors, dtype=int)
    return [("red", "uchar", c[:, 0].tolist()), ("green", "uchar", c[:, 1].tolist()), ("blue", "uchar", c[:, 2].tolist())]


# --------------------------------------------------------------------------- PROX
#: A 2 x 3 grid of vertices (float32-exact coordinates), 4 triangles.
PROX_VERTICES = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0.5], [1, 1, 0.5], [2, 1, 0.25]], dtype=float)
PROX_FACES = [[0, 1, 4], [0, 4, 3], [1, 2, 5], [1, 5, 4]]
PROX_COLORS = np.array([[200, 10, 10], [10, 200, 10], [10, 10, 200], [50, 60, 70], [255, 255, 255], [0, 0, 0]])
#: The red values of the semantics file, and the mpcat40 id each encodes (round(red/5), max 41).
PROX_RED = [10, 13, 50, 25, 207, 255]
PROX_MPCAT = [2, 3, 10, 5, 41, 41]  # floor, chair (13/5 = 2.6), sofa, table, unlabeled, unlabeled (clipped)


def write_prox(root: Path, scene: str = "MPH16", binary: bool = True, semantics: bool = True, plain: bool = True) -> Path:
    """``root/scenes/{scene}.ply`` (+ ``root/scenes_semantics/{scene}_withlabels.ply``); returns ``root``."""
    writer = write_binary_ply if binary else write_ascii_ply
    if plain:
        writer(root / "scenes" / f"{scene}.ply", xyz_props(PROX_VERTICES) + rgb_props(PROX_COLORS), PROX_FACES)
    if semantics:
        sem_rgb = np.stack([PROX_RED, [0] * 6, [0] * 6], axis=1)
        write_ascii_ply(root / "scenes_semantics" / f"{scene}_withlabels.ply", xyz_props(PROX_VERTICES) + rgb_props(sem_rgb), PROX_FACES)
    return root


# --------------------------------------------------------------------------- Replica
#: Three unit quads side by side (x = 0..1, 2..3, 4..5) at heights z = 0, 1, 2.
REPLICA_VERTICES = np.array([[x0 + dx, dy, z] for x0, z in ((0, 0), (2, 1), (4, 2)) for dx, dy in ((0, 0), (1, 0), (1, 1), (0, 1))], dtype=float)
REPLICA_QUADS = [[0, 1, 2, 3], [4, 5, 6, 7], [8, 9, 10, 11], [3, 2, 6, 7]]
REPLICA_OBJECT_IDS = [0, 1, 1, 2]  # wall, chair (two quads), an object whose label is negative
REPLICA_INFO = {
    "classes": [{"id": 20, "name": "chair"}, {"id": 93, "name": "wall"}, {"id": 33, "name": "countertop"}],
    "objects": [
        {"id": 0, "class_id": 93, "class_name": "wall",
         "oriented_bbox": {"abb": {"center": [0.5, 0.5, 0], "sizes": [1, 1, 0]},
                           "orientation": {"rotation": [0, 0, 0, 1], "translation": [0, 0, 0]}}},
        {"id": 1, "class_id": 20, "class_name": "chair",
         "oriented_bbox": {"abb": {"center": [3.5, 0.5, 1.5], "sizes": [3, 1, 1]},
                           "orientation": {"rotation": [0, 0, 0, 1], "translation": [0, 0, 0]}}},
        {"id": 2, "class_id": 33, "class_name": "countertop",
         "oriented_bbox": {"abb": {"center": [0, 0, 0], "sizes": [0, 0, 0]},
                           "orientation": {"rotation": [0, 0, 0, 1], "translation": [0, 0, 0]}}},
    ],
    "id_to_label": [93, 20, -1],
}


def write_replica(scene_dir: Path, faces: Sequence[Sequence[int]] = REPLICA_QUADS, object_ids: Sequence[int] = REPLICA_OBJECT_IDS,
                  info: dict | None = REPLICA_INFO) -> Path:
    """``scene_dir/habitat/mesh_semantic.ply`` (+ ``info_semantic.json``); returns the mesh path."""
    v = REPLICA_VERTICES
    normals = np.tile([0.0, 0.0, 1.0], (len(v), 1))
    colors = (np.arange(len(v) * 3).reshape(-1, 3) * 7) % 256
    props = xyz_props(v) + [("nx", "float", normals[:, 0].tolist()), ("ny", "float", normals[:, 1].tolist()),
                            ("nz", "float", normals[:, 2].tolist())] + rgb_props(colors)
    mesh = write_binary_ply(scene_dir / "habitat" / "mesh_semantic.ply", props, faces, [("object_id", "int", list(object_ids))])
    if info is not None:
        (mesh.parent / "info_semantic.json").write_text(json.dumps(info))
    return mesh


def replica_colors() -> np.ndarray:
    return ((np.arange(len(REPLICA_VERTICES) * 3).reshape(-1, 3) * 7) % 256).astype(np.uint8)


# --------------------------------------------------------------------------- generic meshes
OBJ_VERTICES = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 1]], dtype=float)
OBJ_FACES = [[0, 1, 2], [0, 2, 3]]


def write_obj(path: Path, vertices: np.ndarray = OBJ_VERTICES, faces: Sequence[Sequence[int]] = OBJ_FACES) -> Path:
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in np.asarray(vertices, dtype=float).tolist()]
    lines += ["f " + " ".join(str(i + 1) for i in f) for f in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


def write_json(path: Path, obj) -> Path:
    path.write_text(json.dumps(obj))
    return path


# --------------------------------------------------------------------------- pytest fixtures
@pytest.fixture
def prox_root(tmp_path: Path) -> Path:
    """A PROX layout with MPH16 (binary plain scene, ascii semantics)."""
    return write_prox(tmp_path / "prox")


@pytest.fixture
def replica_mesh(tmp_path: Path) -> Path:
    """A Replica scene ``room_0`` with 4 quads and its info_semantic.json."""
    return write_replica(tmp_path / "room_0")
