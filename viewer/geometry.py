"""Geometry the viewer draws and picks on (numpy only; no window).

* :class:`DisplayMesh` - the scene mesh as drawn: per-vertex colours and labels, per-face
  labels and instance ids; a decimated preview for big scenes.
* :func:`sensor_box_edges` - the 12 edges of the body-centred sensor grid box.
* :func:`ui_heading_toward` - the heading that faces a point.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from ssomotion.body.heading import heading_towards
from ssomotion.occupancy.config import DEFAULT_GRID, SensorGridConfig
from ssomotion.occupancy.frame import BodyFrame
from ssomotion.scene.scene import Scene
from ssomotion.semantics.groups import STRUCTURE_CLASSES, WALKABLE_CLASSES, WALL_CLASSES, label_mask

log = logging.getLogger(__name__)

#: Scenes with more faces are drawn (and picked) as a decimated preview.
MAX_DISPLAY_FACES = 500_000
#: Face count the preview of a big scene is decimated to.
PREVIEW_FACES = 300_000
#: Display meshes with more faces get a coarser preview of about this many faces, drawn
#: while a motion plays (software OpenGL renders ~100k faces in a few ms; the full display
#: mesh is drawn again on pause).
PLAYBACK_FACES = 100_000

#: Membership tables over the global label ids of the shared label groups
#: (:mod:`ssomotion.semantics.groups`): where a body can stand and walk (a click there is a
#: floor goal), the room's structure (never a task target) and the faces the wall cut-away
#: may hide.
FLOOR_LABELS = label_mask(WALKABLE_CLASSES)
STRUCTURE_LABELS = label_mask(STRUCTURE_CLASSES)
WALL_LABELS = label_mask(WALL_CLASSES)


@dataclass(frozen=True, eq=False)
class DisplayMesh:
    """The scene mesh as the viewer draws and picks it.

    Attributes:
        vertices: ``(V, 3) float64`` world, metres.
        faces: ``(F, 3) int64``.
        colors: ``(V, 3) uint8`` vertex colours.
        vertex_labels: ``(V,) int32`` global label ids.
        face_labels: ``(F,) int32`` global label ids.
        face_instances: ``(F,) int32`` object instance ids, -1 = none.
        decimated_from: face count of the full scene when this is a preview, else None.
    """

    vertices: np.ndarray
    faces: np.ndarray
    colors: np.ndarray
    vertex_labels: np.ndarray
    face_labels: np.ndarray
    face_instances: np.ndarray
    decimated_from: int | None = None

    @property
    def wall_faces(self) -> np.ndarray:
        """``(F,) bool`` faces labelled as walls / ceiling (see :data:`~ssomotion.semantics.groups.WALL_CLASSES`)."""
        return WALL_LABELS[self.face_labels]

    def face_centers(self) -> np.ndarray:
        """``(F, 3) float64`` face centroids."""
        return self.vertices[self.faces].mean(1)


def face_instances(scene: Scene) -> np.ndarray:
    """``(F,) int32`` instance id per face (-1 = none); per-vertex ids take the face's first vertex."""
    n_faces = len(scene.faces)
    ids = scene.instance_ids
    if ids is None:
        return np.full(n_faces, -1, np.int32)
    ids = np.asarray(ids, np.int32)
    if len(ids) == n_faces and len(ids) != len(scene.vertices):
        return ids
    if len(ids) == len(scene.vertices):
        return ids[scene.faces[:, 0]]
    return ids if len(ids) == n_faces else np.full(n_faces, -1, np.int32)


def display_mesh(scene: Scene, max_faces: int = MAX_DISPLAY_FACES, preview_faces: int = PREVIEW_FACES) -> DisplayMesh:
    """The :class:`DisplayMesh` of ``scene``: the scene itself, or for more than ``max_faces``
    faces a decimated preview of about ``preview_faces`` faces whose colours, labels and
    instance ids are taken from the nearest original vertex / face."""
    n_faces = len(scene.faces)
    f_inst = face_instances(scene)
    if n_faces <= max_faces:
        return DisplayMesh(
            vertices=np.asarray(scene.vertices, np.float64), faces=np.asarray(scene.faces, np.int64),
            colors=np.asarray(scene.colors, np.uint8), vertex_labels=scene.vertex_labels(),
            face_labels=scene.face_label_array(), face_instances=f_inst,
        )  # fmt: skip
    return _decimated(scene, f_inst, preview_faces)


def _decimated(scene: Scene, f_inst: np.ndarray, target: int) -> DisplayMesh:
    """Vertex-clustering preview of ``scene`` (see :func:`cluster_decimate`)."""
    return cluster_decimate(np.asarray(scene.vertices, np.float64), np.asarray(scene.faces, np.int64),
                            np.asarray(scene.colors, np.uint8), scene.vertex_labels(), scene.face_label_array(), f_inst,
                            target, scene.name)


def playback_preview(mesh: DisplayMesh, target: int = PLAYBACK_FACES) -> DisplayMesh | None:
    """A coarser copy of a display mesh with more than ``target`` faces, for playback (None
    for smaller meshes). Its ``decimated_from`` is the full scene's face count."""
    if len(mesh.faces) <= target:
        return None
    out = cluster_decimate(mesh.vertices, mesh.faces, mesh.colors, mesh.vertex_labels, mesh.face_labels,
                           mesh.face_instances, target, "playback preview")
    return DisplayMesh(out.vertices, out.faces, out.colors, out.vertex_labels, out.face_labels, out.face_instances,
                       decimated_from=mesh.decimated_from or len(mesh.faces))


def cluster_decimate(verts: np.ndarray, faces: np.ndarray, colors: np.ndarray, vertex_labels: np.ndarray,
                     face_labels: np.ndarray, f_inst: np.ndarray, target: int, name: str = "") -> DisplayMesh:
    """Vertex-clustering preview of about ``target`` faces (``vtkQuadricClustering``: a few
    seconds for millions of faces, where quadric edge collapse takes half a minute),
    attributes from the nearest original vertex / face centre."""
    import pyvista as pv
    from scipy.spatial import cKDTree
    from vtkmodules.vtkFiltersCore import vtkQuadricClustering

    verts = np.asarray(verts, np.float64)
    faces = np.asarray(faces, np.int64)
    n_faces = len(faces)
    tri = verts[faces]
    area = 0.5 * float(np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum())
    mesh = pv.PolyData(verts, np.column_stack([np.full(n_faces, 3, np.int64), faces]).ravel())
    spacing = math.sqrt(max(area, 1e-12) / (target / 2.0))  # about two triangles per cell face
    for _ in range(3):
        alg = vtkQuadricClustering()
        alg.SetInputData(mesh)
        alg.SetAutoAdjustNumberOfDivisions(False)
        alg.SetDivisionOrigin(*verts.min(0))
        alg.SetDivisionSpacing(spacing, spacing, spacing)
        alg.Update()
        reduced = pv.wrap(alg.GetOutput())
        if 0.5 * target <= reduced.n_cells <= 1.25 * target:
            break
        spacing *= math.sqrt(max(reduced.n_cells, 1) / target)
    out_v = np.asarray(reduced.points, np.float64)
    out_f = reduced.regular_faces.astype(np.int64)
    _, nearest_v = cKDTree(verts).query(out_v)
    _, nearest_f = cKDTree(tri.mean(1)).query(out_v[out_f].mean(1))
    log.info("%s: %d faces, drawn as a %d-face preview", name or "mesh", n_faces, len(out_f))
    return DisplayMesh(
        vertices=out_v, faces=out_f, colors=np.asarray(colors, np.uint8)[nearest_v],
        vertex_labels=np.asarray(vertex_labels)[nearest_v], face_labels=np.asarray(face_labels)[nearest_f],
        face_instances=np.asarray(f_inst)[nearest_f], decimated_from=n_faces,
    )  # fmt: skip


# --------------------------------------------------------------------------- sensor grid
def sensor_box_corners(frame: BodyFrame, grid: SensorGridConfig = DEFAULT_GRID) -> np.ndarray:
    """``(8, 3) float64`` world corners of the sensor grid box (4 x 4 x 3.2 m by default),
    in the order of the bits (x, y, z) of the corner index (bit set = + side)."""
    hx, hy, hz = grid.half_extent
    local = np.array([[(hx if i & 1 else -hx), (hy if i & 2 else -hy), (hz if i & 4 else -hz)] for i in range(8)])
    return frame.to_world(local)


#: The 12 box edges as pairs of corner indices of :func:`sensor_box_corners`.
BOX_EDGES = np.array([(a, a | b) for b in (1, 2, 4) for a in range(8) if not a & b], np.int64)


def sensor_box_edges(frame: BodyFrame, grid: SensorGridConfig = DEFAULT_GRID) -> np.ndarray:
    """``(12, 2, 3) float64`` world end points of the sensor box edges."""
    return sensor_box_corners(frame, grid)[BOX_EDGES]


# --------------------------------------------------------------------------- headings
def ui_heading_toward(origin, target) -> float | None:
    """Heading in degrees (0 faces +y, counter-clockwise) from ``origin`` toward ``target``
    (x, y used), or None when they are closer than 1 cm."""
    if math.hypot(float(target[0]) - float(origin[0]), float(target[1]) - float(origin[1])) < 0.01:
        return None
    return math.degrees(heading_towards(origin, target))  # degrees: the panel's unit


def wrap_degrees(deg: float) -> float:
    """``deg`` wrapped into (-180, 180]."""
    d = math.fmod(float(deg) + 180.0, 360.0)
    if d <= 0:
        d += 360.0
    return d - 180.0
