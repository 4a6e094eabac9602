"""Signed distance to ONE object's own mesh, for the sit / lie penetration metric.

The official scripts sample a precomputed SDF of the interaction object alone (not of the
whole scene). Here an object's mesh is split into its connected components (the
procedural furniture is a union of closed boxes and cylinders) and each component is
handled by the most exact method it allows:

* closed convex component: exact signed distance *inside* from its face planes
  (``max_j n_j . p + d_j``, negative); outside, a positive lower bound of the distance
  (the larger of the plane distance and the distance to its bounding box);
* closed non-convex component: ``trimesh.proximity.signed_distance`` (exact);
* open surfaces (scans): voxelised at ``pitch``, filled (in 3-D and per horizontal slice,
  so a scan open at the bottom is solid), and turned into a signed distance grid (:func:`ssomotion.model.sdf.signed_distance`) sampled trilinearly.

The object's value is the minimum over its components (the union of the solids). Inside a
component the result is exact up to where two components overlap or abut (there the depth
is that of the deepest component alone, a lower bound). Components are only evaluated for
points inside their bounding box, so a query costs little away from the object.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh
from scipy import ndimage
from scipy.spatial import ConvexHull

from ssomotion.errors import ValueRangeError
from ssomotion.scene.scene import Scene

#: Voxel pitch of the fallback grid for open components, metres.
DEFAULT_PITCH = 0.01


def _box_distance(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``(N,)`` Euclidean distance from points ``(N, 3)`` to the box ``[lo, hi]`` (0 inside)."""
    d = np.maximum(np.maximum(lo - points, points - hi), 0.0)
    return np.linalg.norm(d, axis=-1)


@dataclass(frozen=True, eq=False)
class _Part:
    """One component: its bounding box and how to evaluate it inside that box."""

    lo: np.ndarray
    hi: np.ndarray
    kind: str  # "convex" | "mesh" | "grid"
    planes: np.ndarray | None = None  # (m, 4) unit normal + offset, n.p + d <= 0 inside
    mesh: trimesh.Trimesh | None = None
    grid: np.ndarray | None = None  # (X, Y, Z) signed distance at voxel centres
    origin: np.ndarray | None = None  # centre of voxel (0, 0, 0)
    pitch: float = 0.0

    def inside_box(self, p: np.ndarray, eps: float = 1e-9) -> np.ndarray:
        return np.all((p >= self.lo - eps) & (p <= self.hi + eps), axis=-1)

    def evaluate(self, p: np.ndarray) -> np.ndarray:
        """``(N,)`` signed distance of points ``(N, 3)`` that lie in this part's box."""
        if self.kind == "convex":
            plane = p @ self.planes[:, :3].T + self.planes[:, 3]  # (N, m)
            return plane.max(axis=-1)
        if self.kind == "mesh":
            return -trimesh.proximity.signed_distance(self.mesh, p)  # trimesh: positive inside
        u = (p - self.origin) / self.pitch  # fractional voxel index
        return ndimage.map_coordinates(self.grid, u.T, order=1, mode="nearest")


@dataclass(frozen=True, eq=False)
class ObjectSDF:
    """Signed distance (metres, negative inside) to the union of an object's components.

    Attributes:
        parts: the components (see the module docstring).
        bounds: ``(2, 3)`` bounds of the object, metres.
        name: a label for messages.
    """

    parts: tuple[_Part, ...]
    bounds: np.ndarray
    name: str = ""

    @classmethod
    def from_mesh(cls, vertices: np.ndarray, faces: np.ndarray, name: str = "", pitch: float = DEFAULT_PITCH) -> "ObjectSDF":
        """Build from an object's triangle mesh ``vertices (V, 3)``, ``faces (F, 3)`` (metres)."""
        mesh = trimesh.Trimesh(np.asarray(vertices, float), np.asarray(faces, np.int64), process=False)
        if len(mesh.faces) == 0:
            raise ValueRangeError(f"object {name!r}: no faces")
        parts, open_parts = _split_closed(mesh)
        if open_parts:  # meshes stored face by face share corners only by position: weld, retry
            welded = trimesh.util.concatenate(open_parts)
            welded.merge_vertices()
            more, open_parts = _split_closed(welded)
            parts += more
        if open_parts:
            parts.append(_grid_part(trimesh.util.concatenate(open_parts), pitch))
        return cls(tuple(parts), np.stack([mesh.vertices.min(0), mesh.vertices.max(0)]), name)

    @classmethod
    def from_scene(cls, scene: Scene, instance: int, pitch: float = DEFAULT_PITCH) -> "ObjectSDF":
        """The object with instance id ``instance`` of ``scene`` (per-vertex or per-face ids)."""
        v, f = object_mesh(scene, instance)
        return cls.from_mesh(v, f, name=f"{scene.name}#{instance}", pitch=pitch)

    def __call__(self, points: np.ndarray) -> np.ndarray:
        return self.query(points)

    def query(self, points: np.ndarray) -> np.ndarray:
        """``(...)`` signed distance of world points ``(..., 3)``, metres (negative inside;
        outside, a positive lower bound of the distance)."""
        p = np.asarray(points, dtype=np.float64)
        if p.shape[-1] != 3:
            raise ValueRangeError(f"SDF query points must be (..., 3), got {p.shape}")
        flat = p.reshape(-1, 3)
        out = np.full(len(flat), np.inf)
        for part in self.parts:
            box = _box_distance(flat, part.lo, part.hi)
            inb = box <= 1e-9
            val = box.copy()
            if inb.any():
                val[inb] = part.evaluate(flat[inb])
            np.minimum(out, val, out=out)
        return out.reshape(p.shape[:-1])


def _split_closed(mesh: trimesh.Trimesh) -> tuple[list[_Part], list[trimesh.Trimesh]]:
    """Connected components of ``mesh``: closed ones as parts, open ones returned as meshes."""
    parts, open_parts = [], []
    for comp in mesh.split(only_watertight=False, repair=False):
        if comp.is_watertight and abs(comp.volume) > 0:
            if comp.volume < 0:  # inverted winding: still a closed solid
                comp.invert()
            parts.append(_closed_part(comp))
        else:
            open_parts.append(comp)
    return parts, open_parts


def _closed_part(comp: trimesh.Trimesh) -> _Part:
    lo, hi = comp.vertices.min(0), comp.vertices.max(0)
    if comp.is_convex:
        hull = ConvexHull(comp.vertices)
        return _Part(lo, hi, "convex", planes=np.unique(np.round(hull.equations, 12), axis=0))
    return _Part(lo, hi, "mesh", mesh=comp)


def _grid_part(mesh: trimesh.Trimesh, pitch: float) -> _Part:
    """Voxelise an open surface, fill what it encloses (in 3-D, and slice by slice in z so a
    scan open at the bottom still gets its inside), and take a signed distance grid."""
    from ssomotion.model.sdf import signed_distance

    vox = mesh.voxelized(pitch)
    shell = np.pad(vox.matrix.astype(bool), 2)
    solid = ndimage.binary_fill_holes(shell)
    for k in range(shell.shape[2]):
        solid[:, :, k] |= ndimage.binary_fill_holes(shell[:, :, k])
    origin = np.asarray(vox.indices_to_points(np.zeros((1, 3), int)))[0] - 2 * pitch  # centre of voxel (0, 0, 0)
    grid = signed_distance(solid, pitch).astype(np.float64)
    lo = origin - pitch / 2
    hi = origin + (np.array(solid.shape) - 0.5) * pitch
    return _Part(lo, hi, "grid", grid=grid, origin=origin, pitch=pitch)


def object_mesh(scene: Scene, instance: int) -> tuple[np.ndarray, np.ndarray]:
    """``(V', 3) float64`` vertices and ``(F', 3) int64`` faces of one object of ``scene``.

    Uses ``scene.instance_ids`` (per vertex: faces whose three vertices carry the id; per face:
    faces with the id). Raises :class:`ValueRangeError` when the scene has no instance ids
    or no face with that id.
    """
    ids = scene.instance_ids
    if ids is None:
        raise ValueRangeError(f"scene {scene.name!r} has no instance ids; cannot isolate object {instance}")
    ids = np.asarray(ids)
    faces = np.asarray(scene.faces)
    if len(ids) == len(scene.vertices):
        keep = np.all(ids[faces] == instance, axis=1)
    elif len(ids) == len(faces):
        keep = ids == instance
    else:
        raise ValueRangeError(f"scene {scene.name!r}: {len(ids)} instance ids match neither vertices nor faces")
    if not keep.any():
        raise ValueRangeError(f"scene {scene.name!r} has no faces of object {instance}")
    return _submesh(scene, keep)


def _submesh(scene: Scene, keep: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(V', 3) float64`` vertices and ``(F', 3) int64`` faces of the faces ``keep (F,) bool``
    of ``scene``, re-indexed to the vertices they use."""
    used, inverse = np.unique(np.asarray(scene.faces)[keep], return_inverse=True)
    return np.asarray(scene.vertices, float)[used], inverse.reshape(-1, 3).astype(np.int64)


def labelled_mesh_in_box(scene: Scene, label: int, bbox: np.ndarray, margin: float = 0.04) -> tuple[np.ndarray, np.ndarray]:
    """``(V', 3)`` vertices and ``(F', 3)`` faces of ``scene`` labelled ``label`` whose three
    vertices lie in ``bbox (2, 3)`` grown by ``margin`` (metres): one object of a scene that
    has semantic labels but no instances (a PROX-E scan), isolated by its SSO component's box.
    Raises :class:`ValueRangeError` when no face qualifies."""
    faces = np.asarray(scene.faces)
    verts = np.asarray(scene.vertices, float)
    box = np.asarray(bbox, float)
    inside = np.all((verts >= box[0] - margin) & (verts <= box[1] + margin), axis=1)
    keep = (scene.face_label_array() == int(label)) & np.all(inside[faces], axis=1)
    if not keep.any():
        raise ValueRangeError(f"scene {scene.name!r} has no faces labelled {label} in the box {box.round(2).tolist()}")
    return _submesh(scene, keep)


@dataclass
class ObjectSDFCache:
    """Builds each object's :class:`ObjectSDF` once per scene (keeps the scenes it saw alive so
    their ids stay unique)."""

    pitch: float = DEFAULT_PITCH
    _store: dict = field(default_factory=dict, repr=False)

    def get(self, scene: Scene, instance: int) -> ObjectSDF:
        key = (id(scene), int(instance))
        if key not in self._store:
            self._store[key] = (scene, ObjectSDF.from_scene(scene, instance, self.pitch))
        return self._store[key][1]

    def get_in_box(self, scene: Scene, label: int, bbox: np.ndarray) -> ObjectSDF:
        """The SDF of the faces labelled ``label`` in ``bbox`` (:func:`labelled_mesh_in_box`):
        an object found in the SSO of a scene without instance ids."""
        box = np.asarray(bbox, float)
        key = (id(scene), "box", int(label), tuple(box.round(4).reshape(-1)))
        if key not in self._store:
            v, f = labelled_mesh_in_box(scene, label, box)
            self._store[key] = (scene, ObjectSDF.from_mesh(v, f, name=f"{scene.name}:{label}@{box.round(2).tolist()}", pitch=self.pitch))
        return self._store[key][1]

    def forget(self, scene: Scene) -> None:
        """Let go of every SDF built for ``scene``."""
        for key in [k for k, (sc, _) in self._store.items() if sc is scene]:
            del self._store[key]

    def __len__(self) -> int:
        return len(self._store)
