"""Scene loaders (PROX, PROX-E/PSI, Replica, any mesh) and ssomotion's own scene files.

Every loader returns a :class:`~ssomotion.scene.scene.Scene` labelled in the global
vocabulary (:data:`ssomotion.semantics.vocab.GLOBAL`), in the file's own coordinates
(metres; PROX and Replica scenes are Z-up already, nothing is rotated). Formats:

``prox``
    ``<root>/scenes/{Scene}.ply``: a triangle mesh with per-vertex colour and no labels.
    When ``<root>/scenes_semantics/{Scene}_withlabels.ply`` exists its labels are used,
    otherwise every vertex is ``unknown`` (with a warning).
``prox-e``
    ``<root>/scenes_semantics/{Scene}_withlabels.ply`` (PROX-E / PSI): the red channel
    carries an mpcat40 id, ``label = round(red / 5)`` clipped to 41. Colours come from
    ``<root>/scenes/{Scene}.ply`` when present, else neutral grey.
``replica``
    ``habitat/mesh_semantic.ply`` (or its scene folder) with ``habitat/info_semantic.json``:
    quad (or triangle) faces, each with an ``object_id``; labels and instances are per face.
``mesh``
    anything trimesh reads (ply, obj, off, stl, glb, gltf), optionally with a labels JSON
    (schema in :func:`read_labels_json`).
``ssomotion``
    our own files, written by :func:`save_scene` (layout in its docstring).
``sso``
    ``compact_occ.npy`` (any ``.npy``) / ``.npz`` occupancy files: :func:`detect_format` reports them,
    :func:`load_scene` refuses them (they are voxels, not meshes; see ``ssomotion.occupancy``).
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from ssomotion.errors import InputFileError, ValueRangeError
from ssomotion.io import atomic_path, save_json
from ssomotion.scene.plyio import PlyData, PlyList, PlyOutElement, encode_ply, read_ply, read_ply_header, triangulate
from ssomotion.scene.scene import Scene, SceneObject
from ssomotion.semantics.vocab import GLOBAL, MPCAT40, Vocabulary, get_vocabulary, to_global

if TYPE_CHECKING:  # imported where a generic mesh is read (its import costs 0.7 s)
    import trimesh

log = logging.getLogger(__name__)

#: Formats :func:`load_scene` reads (plus ``auto``); ``sso`` is detected but not loaded here.
SCENE_FORMATS = ("prox", "prox-e", "replica", "mesh", "ssomotion")
SSO_FORMAT = "sso"
#: Colour given to vertices whose file has none, ``uint8`` RGB.
GREY = (160, 160, 160)
#: PROX-E/PSI: mpcat40 label = round(red / PROX_LABEL_STEP), clipped to PROX_MAX_LABEL.
PROX_LABEL_STEP = 5
PROX_MAX_LABEL = 41
#: First comment line of our own scene PLY files, and their format version.
NATIVE_MAGIC = "ssomotion-scene"
NATIVE_VERSION = 1


# ============================================================================ dispatch
def detect_format(path: str | Path) -> str:
    """Which loader ``path`` needs: one of :data:`SCENE_FORMATS` or ``"sso"``.

    Rules, first match wins: a folder holding ``habitat/mesh_semantic.ply`` is ``replica``,
    one holding ``compact_occ.npy`` is ``sso``; ``*.npy`` (official ``compact_occ.npy``),
    ``compact_occ_info.json`` and ``*.npz`` (ours) are ``sso``; ``mesh_semantic.ply`` is
    ``replica``; a PLY written by :func:`save_scene` (its first comment) is ``ssomotion``;
    ``*_withlabels.ply`` is ``prox-e``; another PLY whose vertices have a ``label``
    property is ``ssomotion``; a PLY inside a folder named ``scenes`` is ``prox``;
    any other file trimesh can read is ``mesh``.
    """
    path = Path(path)
    if not path.exists():
        raise InputFileError(path, "file not found")
    if path.is_dir():
        return _detect_folder(path)
    name, suffix = path.name.lower(), path.suffix.lower()
    if name == "compact_occ_info.json" or suffix in (".npz", ".npy"):
        return SSO_FORMAT
    if name == "mesh_semantic.ply":
        return "replica"
    if suffix == ".ply":
        header = read_ply_header(path)
        vertex = header.element("vertex")
        if any(c.startswith(NATIVE_MAGIC) for c in header.comments):
            return "ssomotion"
        if name.endswith("_withlabels.ply"):
            return "prox-e"
        if vertex is not None and vertex.property("label") is not None:
            return "ssomotion"
        return "prox" if path.parent.name == "scenes" else "mesh"
    import trimesh

    if suffix.lstrip(".") in trimesh.available_formats():
        return "mesh"
    raise InputFileError(path, f"unrecognised scene file type {suffix or '(none)'!r}; expected .ply, "
                               f"{', '.join('.' + f for f in sorted(trimesh.available_formats()) if '.' not in f)} or an SSO file")


def _detect_folder(path: Path) -> str:
    if (path / "habitat" / "mesh_semantic.ply").is_file() or (path / "mesh_semantic.ply").is_file():
        return "replica"
    if (path / "compact_occ.npy").is_file():
        return SSO_FORMAT
    raise InputFileError(path, "is a folder; expected a scene file, a Replica scene folder (habitat/mesh_semantic.ply) "
                               "or an SSO folder (compact_occ.npy)")


def load_scene(path: str | Path, format: str = "auto", labels: str | Path | None = None) -> Scene:
    """Load a scene file as a :class:`Scene` labelled in the global vocabulary.

    Args:
        path: the scene file (or a Replica scene folder).
        format: ``auto`` (see :func:`detect_format`) or one of :data:`SCENE_FORMATS`.
        labels: a labels JSON for a generic ``mesh`` (schema in :func:`read_labels_json`).

    Raises:
        InputFileError: one line naming the file, for a missing or malformed file, an SSO
            file (use the occupancy loader), or an unknown ``format``.
    """
    path = Path(path)
    fmt = str(format).lower()
    if fmt != "auto" and fmt not in SCENE_FORMATS and fmt != SSO_FORMAT:
        raise InputFileError(path, f"unknown scene format {format!r}; expected one of {['auto', *SCENE_FORMATS]}")
    if not path.exists():
        raise InputFileError(path, "file not found")
    if fmt == "auto":
        fmt = detect_format(path)
    if fmt == SSO_FORMAT:
        raise InputFileError(path, "is a scene semantic occupancy (SSO) file, not a mesh; load it with the ssomotion.occupancy loader")
    if labels is not None and fmt != "mesh":
        raise InputFileError(labels, f"a labels JSON applies to generic meshes (format 'mesh') only, not to {fmt!r} scenes")
    if fmt == "mesh":
        return load_mesh(path, labels)
    return _LOADERS[fmt](path)


# ============================================================================ shared helpers
def _make_scene(path: Path, **fields: Any) -> Scene:
    """``Scene(**fields)``, its validation errors re-raised as one line naming ``path``."""
    try:
        return Scene(**fields)
    except ValueRangeError as e:
        raise InputFileError(path, str(e)) from None


def _check_geometry(path: Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    """Reject meshes without faces and vertices that are NaN/inf, naming ``path``."""
    if len(faces) == 0:
        raise InputFileError(path, "has no faces (a point cloud?); expected a triangle or polygon mesh")
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        raise InputFileError(path, f"{int(bad.sum())} of {len(vertices)} vertices are NaN or infinite (first: vertex {int(np.argmax(bad))})")


def _grey(n: int) -> np.ndarray:
    """``(n, 3) uint8`` neutral grey."""
    return np.tile(np.asarray(GREY, dtype=np.uint8), (n, 1))


def _to_uint8_colors(rgb: np.ndarray) -> np.ndarray:
    """``(V, 3)`` colours of any dtype -> ``uint8``; floats are taken as 0..1."""
    rgb = np.asarray(rgb)
    if rgb.dtype.kind == "f":
        rgb = np.rint(np.clip(rgb, 0.0, 1.0) * 255.0)
    return np.clip(rgb, 0, 255).astype(np.uint8)


def _ply_vertices(ply: PlyData, path: Path) -> np.ndarray:
    """``(V, 3) float64`` vertex positions of a read PLY."""
    vertex = ply.elements.get("vertex", {})
    missing = [a for a in "xyz" if a not in vertex]
    if missing:
        raise InputFileError(path, f"PLY vertex element lacks {'/'.join(missing)}; expected float x, y, z per vertex")
    return np.stack([vertex[a] for a in "xyz"], axis=1).astype(np.float64)


def _ply_colors(ply: PlyData) -> np.ndarray | None:
    """``(V, 3) uint8`` per-vertex colour (``red/green/blue`` or ``diffuse_*``), or ``None``."""
    vertex = ply.elements.get("vertex", {})
    for names in (("red", "green", "blue"), ("diffuse_red", "diffuse_green", "diffuse_blue"), ("r", "g", "b")):
        if all(n in vertex for n in names):
            return _to_uint8_colors(np.stack([vertex[n] for n in names], axis=1))
    return None


def _ply_polygons(ply: PlyData, path: Path) -> PlyList:
    face = ply.elements.get("face", {})
    lists = face.get("vertex_indices", face.get("vertex_index"))
    if not isinstance(lists, PlyList) or len(lists.counts) == 0:
        raise InputFileError(path, "has no faces (a point cloud?); expected a 'face' element with vertex_indices")
    return lists


def _ply_mesh(path: Path) -> tuple[PlyData, np.ndarray, np.ndarray, np.ndarray]:
    """Read a PLY mesh: ``(ply, vertices (V,3) float64, triangles (T,3) int64, source (T,) int64)``;
    ``source`` maps each triangle to the PLY face it was split from."""
    ply = read_ply(path)
    vertices = _ply_vertices(ply, path)
    triangles, source = triangulate(_ply_polygons(ply, path))
    _check_geometry(path, vertices, triangles)
    return ply, vertices, triangles, source


def _unknown_labels(n: int) -> np.ndarray:
    return np.full(n, GLOBAL.unknown_id, dtype=np.int32)


def _read_json(path: Path) -> Any:
    if not path.is_file():
        raise InputFileError(path, "file not found")
    try:
        return json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise InputFileError(path, f"is not valid JSON ({e})") from None


# ============================================================================ PROX / PROX-E
def prox_layout(path: str | Path) -> tuple[Path | None, Path | None]:
    """``(plain scene, semantics)`` paths of a PROX scene, each ``None`` when absent.

    ``path`` is either ``<root>/scenes/{Scene}.ply`` or
    ``<root>/scenes_semantics/{Scene}_withlabels.ply``; the other file is looked up at the
    same ``<root>``.
    """
    path = Path(path)
    if path.parent.name == "scenes_semantics" and path.stem.endswith("_withlabels"):
        plain = path.parent.parent / "scenes" / f"{path.stem[:-len('_withlabels')]}.ply"
        return (plain if plain.is_file() else None), path
    if path.parent.name == "scenes":
        sem = path.parent.parent / "scenes_semantics" / f"{path.stem}_withlabels.ply"
        return path, (sem if sem.is_file() else None)
    return (None, path) if path.stem.endswith("_withlabels") else (path, None)


def _prox_name(path: Path) -> str:
    return path.stem[:-len("_withlabels")] if path.stem.endswith("_withlabels") else path.stem


def prox_labels(ply: PlyData, path: Path) -> np.ndarray:
    """``(V,) int32`` global labels from a PROX-E/PSI PLY's red channel.

    ``mpcat40 = clip(round(red / 5), 0, 41)`` with ``red`` in 0..255 (float reds in 0..1
    are scaled by 255 first), then mapped by name to the global vocabulary.
    """
    red = ply.elements.get("vertex", {}).get("red")
    if red is None:
        raise InputFileError(path, "has no 'red' vertex property; expected PROX-E labels coded as red = 5 * mpcat40 id")
    red = red.astype(np.float64) * (255.0 if red.dtype.kind == "f" else 1.0)
    mpcat = np.clip(np.rint(red / PROX_LABEL_STEP), 0, PROX_MAX_LABEL).astype(np.int64)
    return to_global(MPCAT40)[mpcat]


def _companion(path: Path, n_vertices: int, role: str) -> PlyData:
    """Read the other file of a PROX pair and check it has the same ``n_vertices``."""
    ply = read_ply(path)
    if ply.count("vertex") != n_vertices:
        raise InputFileError(path, f"has {ply.count('vertex')} vertices but its {role} has {n_vertices}; "
                                   "expected the same geometry in scenes/ and scenes_semantics/")
    return ply


def load_prox(path: str | Path) -> Scene:
    """A PROX ``scenes/{Scene}.ply``: colours from it, labels from ``scenes_semantics/`` if present."""
    path = Path(path)
    ply, vertices, faces, _ = _ply_mesh(path)
    _, sem_path = prox_layout(path)
    if sem_path is not None:
        labels = prox_labels(_companion(sem_path, len(vertices), "plain scene"), sem_path)
    else:
        expected = path.parent.parent / "scenes_semantics" / f"{path.stem}_withlabels.ply"
        log.warning("%s: no semantics file (looked for %s); every vertex is labelled 'unknown'", path, expected)
        labels = _unknown_labels(len(vertices))
    colors = _ply_colors(ply)
    return _make_scene(path, name=path.stem, vertices=vertices, faces=faces,
                       colors=colors if colors is not None else _grey(len(vertices)), labels=labels,
                       source=str(path), meta={"format": "prox", "label_source": str(sem_path) if sem_path else None})


def load_prox_e(path: str | Path) -> Scene:
    """A PROX-E/PSI ``scenes_semantics/{Scene}_withlabels.ply``: labels from its red channel,
    colours from the plain PROX scene when found, else grey."""
    path = Path(path)
    ply, vertices, faces, _ = _ply_mesh(path)
    plain_path, _ = prox_layout(path)
    colors = None
    if plain_path is not None:
        colors = _ply_colors(_companion(plain_path, len(vertices), "semantics file"))
    return _make_scene(path, name=_prox_name(path), vertices=vertices, faces=faces,
                       colors=colors if colors is not None else _grey(len(vertices)), labels=prox_labels(ply, path),
                       source=str(path), meta={"format": "prox-e", "color_source": str(plain_path) if plain_path else None})


# ============================================================================ Replica
def replica_layout(path: str | Path) -> tuple[Path, Path]:
    """``(mesh_semantic.ply, info_semantic.json)`` of a Replica scene given its mesh, its
    ``habitat`` folder or its scene folder (the json may not exist)."""
    path = Path(path)
    if path.is_dir():
        habitat = path / "habitat" if (path / "habitat" / "mesh_semantic.ply").is_file() else path
        path = habitat / "mesh_semantic.ply"
    return path, path.parent / "info_semantic.json"


def _replica_name(mesh_path: Path) -> str:
    folder = mesh_path.parent
    return folder.parent.name if folder.name == "habitat" else folder.name


def load_replica(path: str | Path) -> Scene:
    """A Replica scene: per-face labels and instances from ``object_id`` + ``info_semantic.json``.

    Each quad is split into two triangles (``abc``, ``acd``) that keep its object id.
    ``Scene.instance_ids`` is ``(F,) int32`` (the object id, -1 for none);
    ``Scene.face_labels`` the object's class mapped by name to the global vocabulary
    (void for negative ids). ``Scene.objects`` has one entry per object of the json that
    owns faces, with its axis-aligned bbox from those faces' vertices (``yaw`` 0).
    """
    mesh_path, info_path = replica_layout(path)
    ply, vertices, faces, source = _ply_mesh(mesh_path)
    object_id = ply.elements["face"].get("object_id")
    if object_id is None or isinstance(object_id, PlyList):
        raise InputFileError(mesh_path, "faces have no 'int object_id' property; expected Replica's habitat/mesh_semantic.ply")
    instances = object_id[source].astype(np.int32)
    instances[instances < 0] = -1
    colors = _ply_colors(ply)
    if info_path.is_file():
        labels, objects = _replica_semantics(_read_json(info_path), info_path, instances, vertices, faces)
    else:
        log.warning("%s: no %s beside it; every face with an object id is labelled 'unknown'", mesh_path, info_path.name)
        labels, objects = np.where(instances >= 0, GLOBAL.unknown_id, 0).astype(np.int32), ()
    return _make_scene(mesh_path, name=_replica_name(mesh_path), vertices=vertices, faces=faces,
                       colors=colors if colors is not None else _grey(len(vertices)), face_labels=labels,
                       instance_ids=instances, objects=objects, source=str(mesh_path),
                       meta={"format": "replica", "label_source": str(info_path) if info_path.is_file() else None})


def _replica_classes(info: Any, info_path: Path) -> dict[int, str]:
    """``class id -> name`` from the json's ``classes`` list."""
    try:
        return {int(c["id"]): str(c["name"]) for c in info["classes"]}
    except (KeyError, TypeError, ValueError):
        raise InputFileError(info_path, "expected 'classes' to be a list of {id, name} entries") from None


def _replica_objects(info: Any, info_path: Path, classes: dict[int, str]) -> dict[int, dict]:
    """``object id -> object entry`` from the json's ``objects`` list, class ids checked."""
    try:
        objects = {int(o["id"]): o for o in info["objects"]}
        class_ids = {oid: int(o["class_id"]) for oid, o in objects.items()}
    except (KeyError, TypeError, ValueError):
        raise InputFileError(info_path, "expected 'objects' to be a list of {id, class_id, class_name, ...} entries") from None
    for oid, cid in class_ids.items():
        if cid >= 0 and cid not in classes:
            raise InputFileError(info_path, f"object {oid} has class_id {cid}, which is not in 'classes'")
    return objects


def _replica_id_to_label(info: Any, info_path: Path, objects: dict[int, dict]) -> np.ndarray:
    """``(max object id + 1,) int64`` class id per object id (from ``id_to_label``, else the objects)."""
    if "id_to_label" in info:
        try:
            return np.asarray(info["id_to_label"], dtype=np.int64).reshape(-1)
        except (TypeError, ValueError):
            raise InputFileError(info_path, "expected 'id_to_label' to be a list of integer class ids") from None
    table = np.full(max(objects, default=-1) + 1, -1, dtype=np.int64)
    for oid, o in objects.items():
        if oid >= 0:
            table[oid] = int(o["class_id"])
    return table


def _replica_semantics(info: Any, info_path: Path, instances: np.ndarray, vertices: np.ndarray,
                       faces: np.ndarray) -> tuple[np.ndarray, tuple[SceneObject, ...]]:
    """Per-face global labels ``(F,) int32`` and the scene objects, checked against the mesh."""
    if not isinstance(info, dict):
        raise InputFileError(info_path, "expected a JSON object with 'classes', 'objects' and 'id_to_label'")
    classes = _replica_classes(info, info_path)
    objects = _replica_objects(info, info_path, classes)
    id_to_label = _replica_id_to_label(info, info_path, objects)
    used = np.unique(instances[instances >= 0])
    if len(used) and used[-1] >= len(id_to_label):
        raise InputFileError(info_path, f"id_to_label has {len(id_to_label)} entries but {info_path.parent / 'mesh_semantic.ply'} "
                                        f"uses object id {int(used[-1])}")
    missing = [int(o) for o in used if int(o) not in objects]
    if missing:
        raise InputFileError(info_path, f"object id {missing[0]} is used by the mesh but not listed in 'objects' "
                                        f"({len(missing)} such ids)")
    lut = np.zeros(len(id_to_label) + 1, dtype=np.int32)  # last slot: faces without an object
    for oid in used:
        cid = int(id_to_label[oid])
        if cid >= 0 and cid not in classes:
            raise InputFileError(info_path, f"id_to_label maps object {int(oid)} to class {cid}, which is not in 'classes'")
        lut[oid] = GLOBAL.id_of(classes[cid]) if cid >= 0 else 0
    labels = lut[np.where(instances >= 0, instances, len(id_to_label))]
    return labels, _replica_scene_objects(objects, used, lut, classes, id_to_label, instances, vertices, faces)


def _replica_scene_objects(objects: dict[int, dict], used: np.ndarray, lut: np.ndarray, classes: dict[int, str],
                           id_to_label: np.ndarray, instances: np.ndarray, vertices: np.ndarray,
                           faces: np.ndarray) -> tuple[SceneObject, ...]:
    """One :class:`SceneObject` per used object id, bbox = bounds of its faces' vertices."""
    lo, hi = _bounds_per_instance(instances, vertices, faces, len(id_to_label))
    out = []
    for oid in used.tolist():
        cid = int(id_to_label[oid])
        category = str(objects[oid].get("class_name") or (classes[cid] if cid >= 0 else "void"))
        out.append(SceneObject(instance=oid, category=category, label=int(lut[oid]), bbox=np.stack([lo[oid], hi[oid]])))
    return tuple(out)


def _bounds_per_instance(instances: np.ndarray, vertices: np.ndarray, faces: np.ndarray,
                         n: int) -> tuple[np.ndarray, np.ndarray]:
    """``(n, 3)`` min and max corner of the vertices of each instance's faces (``inf`` if none).

    Faces are grouped by instance with one sort, then reduced per group (``reduceat``).
    """
    lo = np.full((n, 3), np.inf)
    hi = np.full((n, 3), -np.inf)
    keep = np.flatnonzero(instances >= 0)
    if len(keep) == 0:
        return lo, hi
    keep = keep[np.argsort(instances[keep], kind="stable")]
    inst = instances[keep]
    corners = [vertices[faces[keep, j]] for j in range(3)]  # 3 x (K, 3), grouped by instance
    starts = np.flatnonzero(np.r_[True, inst[1:] != inst[:-1]])
    lo[inst[starts]] = np.minimum.reduceat(np.minimum(np.minimum(*corners[:2]), corners[2]), starts, axis=0)
    hi[inst[starts]] = np.maximum.reduceat(np.maximum(np.maximum(*corners[:2]), corners[2]), starts, axis=0)
    return lo, hi


# ============================================================================ generic mesh
def load_mesh(path: str | Path, labels: str | Path | None = None) -> Scene:
    """Any mesh trimesh reads; multi-geometry files (glb) are concatenated in scene-graph order.

    Colours are the vertex colours when the file has them, else grey ``(160, 160, 160)``.
    Labels come from ``labels`` (see :func:`read_labels_json`); without it every vertex is
    ``unknown`` and a warning says so. Vertex order is the file's (``process=False``,
    ``maintain_order=True``), so per-vertex labels index the file's vertices.
    """
    path = Path(path)
    mesh = _trimesh_load(path)
    vertices = np.asarray(mesh.vertices, dtype=np.float64).reshape(-1, 3)
    faces = np.asarray(mesh.faces, dtype=np.int64).reshape(-1, 3)
    _check_geometry(path, vertices, faces)
    if labels is not None:
        label_fields = read_labels_json(labels, len(vertices), len(faces))
    else:
        log.warning("%s: no labels JSON given; every vertex is labelled 'unknown'", path)
        label_fields = {"labels": _unknown_labels(len(vertices))}
    return _make_scene(path, name=path.stem, vertices=vertices, faces=faces, colors=_mesh_colors(mesh),
                       source=str(path), meta={"format": "mesh", "label_source": str(labels) if labels else None},
                       **label_fields)


def _trimesh_load(path: Path) -> trimesh.Trimesh:
    """Read ``path`` with trimesh into one Trimesh (geometries concatenated with their transforms)."""
    import trimesh

    if not path.is_file():
        raise InputFileError(path, "is a folder; expected a mesh file" if path.is_dir() else "file not found")
    try:
        scene = trimesh.load_scene(path, process=False, maintain_order=True)
    except Exception as e:  # trimesh raises anything from a corrupt file; report it on one line
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise InputFileError(path, f"cannot be read as a mesh ({first})") from None
    meshes = [g for g in scene.dump() if isinstance(g, trimesh.Trimesh) and len(g.faces)]
    if not meshes:
        raise InputFileError(path, "has no faces (a point cloud or empty scene?); expected a triangle mesh")
    return meshes[0] if len(meshes) == 1 else trimesh.util.concatenate(meshes)


def _mesh_colors(mesh: trimesh.Trimesh) -> np.ndarray:
    """``(V, 3) uint8`` vertex colours of ``mesh``, or grey where it has none."""
    visual = mesh.visual
    if getattr(visual, "kind", None) in ("vertex", "face"):
        colors = np.asarray(visual.vertex_colors)
        if colors.shape[0] == len(mesh.vertices):
            return colors[:, :3].astype(np.uint8)
    return _grey(len(mesh.vertices))


_LABEL_KEYS = ("vertex_labels", "face_labels", "vertex_label_names", "face_label_names")


def read_labels_json(path: str | Path, n_vertices: int, n_faces: int) -> dict[str, np.ndarray]:
    """Read a labels JSON for a generic mesh; returns ``{"labels": (V,) int32}`` or
    ``{"face_labels": (F,) int32}`` in global ids.

    Schema (exactly one of the four lists)::

        {
          "vocabulary": "global" | "nyu40" | "mpcat40" | "replica",   # ids' vocabulary; default "global"
          "vertex_labels":      [int, ...],   # one id per vertex, file order
          "face_labels":        [int, ...],   # one id per triangle (quads count as 2, as trimesh splits them)
          "vertex_label_names": [str, ...],   # one class name per vertex (any vocabulary's spelling)
          "face_label_names":   [str, ...]    # one class name per triangle
        }

    Ids are mapped to the global vocabulary by name (:func:`to_global`); names are looked
    up in the global vocabulary (an unknown name becomes ``unknown``, with one warning).
    """
    path = Path(path)
    doc = _read_json(path)
    keys = [k for k in _LABEL_KEYS if isinstance(doc, dict) and k in doc]
    if len(keys) != 1:
        raise InputFileError(path, f"expected a JSON object with exactly one of {list(_LABEL_KEYS)}, found {keys or 'none'}")
    key = keys[0]
    per_face = key.startswith("face")
    expected = n_faces if per_face else n_vertices
    values = doc[key]
    if not isinstance(values, list) or len(values) != expected:
        got = len(values) if isinstance(values, list) else type(values).__name__
        raise InputFileError(path, f"{key!r} has {got} entries; the mesh has {expected} {'faces' if per_face else 'vertices'}")
    ids = _label_names_to_ids(values, path, key) if key.endswith("names") else _label_ids_to_global(values, doc, path, key)
    return {"face_labels" if per_face else "labels": ids}


def _label_ids_to_global(values: list, doc: dict, path: Path, key: str) -> np.ndarray:
    try:
        vocab = get_vocabulary(str(doc.get("vocabulary", "global")))
    except ValueRangeError as e:
        raise InputFileError(path, str(e)) from None
    ids = np.asarray(values)
    if ids.size and (ids.dtype.kind not in "iu"):
        raise InputFileError(path, f"{key!r} must hold integer label ids, got {ids.dtype} values")
    ids = ids.astype(np.int64)
    if ids.size and (ids.min() < 0 or ids.max() >= len(vocab)):
        raise InputFileError(path, f"{key!r} holds ids in [{int(ids.min())}, {int(ids.max())}], beyond the {vocab.name} "
                                   f"vocabulary's [0, {len(vocab) - 1}]")
    return to_global(vocab)[ids]


def _label_names_to_ids(values: list, path: Path, key: str) -> np.ndarray:
    if not all(isinstance(v, str) for v in values):
        raise InputFileError(path, f"{key!r} must hold class-name strings")
    names, inverse = np.unique(np.asarray(values, dtype=object).astype(str), return_inverse=True)
    lut = np.asarray([GLOBAL.id_of(n) for n in names], dtype=np.int32)
    return lut[inverse.reshape(-1)] if len(values) else np.zeros(0, np.int32)


# ============================================================================ our own format
def sidecar_path(path: str | Path) -> Path:
    """``{stem}.objects.json`` beside the scene PLY ``path``."""
    path = Path(path)
    return path.with_name(f"{path.stem}.objects.json")


def save_scene(scene: Scene, path: str | Path) -> Path:
    """Write ``scene`` as ssomotion's own scene format (both files atomically); returns ``path``.

    ``path`` (``.ply``) is a binary little-endian PLY::

        comment ssomotion-scene 1
        comment vocabulary <name> <hash>
        element vertex V:  double x, y, z; uchar red, green, blue; int label; int instance
        element face F:    list uchar int vertex_indices (triangles)
                           [int label]     only for per-face labelled scenes (Replica)
                           [int instance]  only when instance ids are per face

    Vertex ``label`` always holds labels (for per-face scenes: spread to the vertices, as
    :meth:`Scene.vertex_labels` does, so any PLY viewer shows them); when the face
    ``label`` property exists it is the authoritative one. Vertex ``instance`` is -1
    where there is none. The sidecar ``{stem}.objects.json`` holds the name, source, meta,
    vocabulary name and hash, which arrays are per face, and ``objects``
    (:meth:`SceneObject.to_json`). ``meta`` must be JSON-serialisable (tuples come back as lists).
    """
    path = Path(path)
    if path.suffix.lower() != ".ply":
        raise ValueRangeError(f"{path}: scene files are written as .ply, got suffix {path.suffix!r}")
    domain = _instance_domain(scene)
    data = encode_ply(_native_elements(scene, domain), comments=(
        f"{NATIVE_MAGIC} {NATIVE_VERSION}", f"vocabulary {scene.vocabulary.name} {scene.vocabulary.hash}"))
    sidecar = {
        "format": NATIVE_MAGIC, "version": NATIVE_VERSION, "name": scene.name, "source": scene.source,
        "vocabulary": scene.vocabulary.name, "vocabulary_hash": scene.vocabulary.hash,
        "label_domain": "face" if scene.face_labels is not None else "vertex", "instance_domain": domain,
        "meta": scene.meta, "objects": [o.to_json() for o in scene.objects],
    }
    try:
        json.dumps(sidecar, default=_jsonable)
    except TypeError as e:
        raise ValueRangeError(f"scene {scene.name!r}: meta is not JSON-serialisable ({e})") from None
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
        save_json(sidecar_path(path), sidecar)
    return path


def _jsonable(o: Any) -> Any:
    if isinstance(o, (np.generic, np.ndarray)):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"{type(o).__name__} is not JSON serialisable")


def _instance_domain(scene: Scene) -> str | None:
    """``"vertex"``, ``"face"`` or ``None``: what ``scene.instance_ids`` is indexed by."""
    if scene.instance_ids is None:
        return None
    n = len(scene.instance_ids)
    nv, nf = len(scene.vertices), len(scene.faces)
    if n == nv and n == nf:
        return "face" if scene.face_labels is not None else "vertex"
    if n in (nv, nf):
        return "vertex" if n == nv else "face"
    raise ValueRangeError(f"scene {scene.name!r}: {n} instance ids for {nv} vertices and {nf} faces")


def _native_elements(scene: Scene, instance_domain: str | None) -> list[PlyOutElement]:
    v = np.asarray(scene.vertices, dtype=np.float64)
    c = np.asarray(scene.colors, dtype=np.uint8)
    inst = np.asarray(scene.instance_ids, dtype=np.int32) if scene.instance_ids is not None else None
    vertex = {"x": v[:, 0], "y": v[:, 1], "z": v[:, 2], "red": c[:, 0], "green": c[:, 1], "blue": c[:, 2],
              "label": scene.vertex_labels().astype(np.int32),
              "instance": inst if instance_domain == "vertex" else np.full(len(v), -1, np.int32)}
    face: dict[str, np.ndarray] = {"vertex_indices": np.asarray(scene.faces, dtype=np.int32)}
    if scene.face_labels is not None:
        face["label"] = np.asarray(scene.face_labels, dtype=np.int32)
    if instance_domain == "face":
        face["instance"] = inst
    return [PlyOutElement("vertex", vertex), PlyOutElement("face", face)]


def load_native(path: str | Path) -> Scene:
    """Read a scene written by :func:`save_scene`, or any PLY with an int vertex ``label``
    (global ids) and optional ``instance``.

    With the sidecar JSON the saved scene comes back exactly, including its original
    ``name``, ``source`` and ``meta``. Without it (a warning) the scene has no objects, is
    named after the file, and per-vertex instances that are all -1 become ``None``.
    """
    path = Path(path)
    ply, vertices, faces, _ = _ply_mesh(path)
    side_path = sidecar_path(path)
    side = _read_sidecar(side_path) if side_path.is_file() else None
    if side is None:
        log.warning("%s: no %s beside it; the scene has no objects", path, side_path.name)
    vocab = _native_vocabulary(ply, side, path, side_path)
    vertex, face = ply.elements["vertex"], ply.elements["face"]
    labels_kw = {"face_labels": face["label"].astype(np.int32)} if "label" in face else {"labels": vertex["label"].astype(np.int32)}
    colors = _ply_colors(ply)
    side = side or {}
    try:
        objects = tuple(SceneObject.from_json(o) for o in side.get("objects", ()))
    except (KeyError, TypeError, ValueError) as e:
        raise InputFileError(side_path, f"malformed 'objects' entry ({e!r})") from None
    return _make_scene(path, name=str(side.get("name", path.stem)), vertices=vertices, faces=faces,
                       colors=colors if colors is not None else _grey(len(vertices)), vocabulary=vocab,
                       instance_ids=_native_instances(vertex, face, side), objects=objects,
                       source=str(side.get("source", path)), meta=side.get("meta", {"format": "ssomotion"}), **labels_kw)


def _read_sidecar(path: Path) -> dict:
    side = _read_json(path)
    if not isinstance(side, dict) or side.get("format") != NATIVE_MAGIC:
        raise InputFileError(path, f"expected a JSON object with \"format\": \"{NATIVE_MAGIC}\" (an ssomotion scene sidecar)")
    return side


def _native_vocabulary(ply: PlyData, side: dict | None, path: Path, side_path: Path) -> Vocabulary:
    """The vocabulary a native file was written with, checked by hash against this build's."""
    if side is not None:
        name, digest, where = side.get("vocabulary", "global"), side.get("vocabulary_hash"), side_path
    else:
        words = next((c.split() for c in ply.header.comments if c.startswith("vocabulary ")), ["", "global", None])
        name, digest, where = words[1], words[2] if len(words) > 2 else None, path
    try:
        vocab = get_vocabulary(str(name))
    except ValueRangeError as e:
        raise InputFileError(where, str(e)) from None
    if digest is not None and digest != vocab.hash:
        raise InputFileError(where, f"written with a different {vocab.name} vocabulary (hash {digest}, this ssomotion has "
                                    f"{vocab.hash}); its label ids would mean other classes")
    return vocab


def _native_instances(vertex: dict, face: dict, side: dict) -> np.ndarray | None:
    """Instance ids as saved: per face, per vertex, or ``None`` (sidecar says; else guessed)."""
    domain = side.get("instance_domain", "face" if "instance" in face else "vertex")
    if domain == "face" and "instance" in face:
        return face["instance"].astype(np.int32)
    if domain == "vertex" and "instance" in vertex:
        inst = vertex["instance"].astype(np.int32)
        return None if "instance_domain" not in side and (inst == -1).all() else inst
    return None


_LOADERS: dict[str, Callable[[Path], Scene]] = {
    "prox": load_prox, "prox-e": load_prox_e, "replica": load_replica, "ssomotion": load_native,
}


# ============================================================================ PROX out
def prox_class(name: str) -> str:
    """The mpcat40 class a global class name is written as in a PROX file (``misc`` when
    mpcat40 lacks it)."""
    return name if name in MPCAT40.index else "misc"


def save_prox(scene: Scene, root: str | Path, name: str | None = None) -> Path:
    """Write ``scene`` in the PROX layout with per-vertex labels only (no instances, no
    objects): ``root/scenes/{name}.ply`` (colours) and ``root/scenes_semantics/
    {name}_withlabels.ply`` (red = 5 * mpcat40 id; a global class mpcat40 lacks is written
    as ``misc``). Both atomically; returns the semantics file, which :func:`load_scene`
    reads back as ``prox-e``."""
    root, name = Path(root), name or scene.name
    mp = {n: i for i, n in enumerate(MPCAT40.names)}
    lut = np.array([mp[prox_class(n)] for n in GLOBAL.names], np.int64)
    mpcat = lut[scene.vertex_labels()]
    v = np.asarray(scene.vertices, np.float64)
    face = PlyOutElement("face", {"vertex_indices": np.asarray(scene.faces, np.int32)})

    def vertex(rgb: np.ndarray) -> PlyOutElement:
        return PlyOutElement("vertex", {"x": v[:, 0], "y": v[:, 1], "z": v[:, 2], "red": rgb[:, 0], "green": rgb[:, 1],
                                        "blue": rgb[:, 2]})

    sem_rgb = np.zeros((len(v), 3), np.uint8)
    sem_rgb[:, 0] = np.clip(mpcat * PROX_LABEL_STEP, 0, 255)
    plain, sem = root / "scenes" / f"{name}.ply", root / "scenes_semantics" / f"{name}_withlabels.ply"
    for path, rgb in ((plain, np.asarray(scene.colors, np.uint8)), (sem, sem_rgb)):
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(path) as tmp:
            tmp.write_bytes(encode_ply([vertex(rgb), face], comments=("written by ssomotion save_prox",)))
    return sem
