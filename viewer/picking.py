"""Ray picking on the scene: which surface, label and object instance a ray hits first.

The window turns a mouse position into a world ray (camera position, direction through
the pixel); everything after that lives here and is tested without a window.
:class:`MeshPicker` casts against the drawn :class:`~viewer.geometry.DisplayMesh` with
trimesh; :class:`OccupancyPicker` marches the SSO voxels (scenes loaded from SSO files,
which have no mesh).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ssomotion.errors import ValueRangeError
from ssomotion.occupancy.sso import SceneOccupancy
from ssomotion.semantics.vocab import GLOBAL
from viewer.geometry import FLOOR_LABELS, STRUCTURE_LABELS, DisplayMesh

#: Hit kinds: where a body can walk, building structure, an object (a task target).
FLOOR, STRUCTURE, OBJECT = "floor", "structure", "object"


def classify(label: int, instance: int = -1) -> str:
    """:data:`FLOOR`, :data:`STRUCTURE` or :data:`OBJECT` for a hit label / instance."""
    if FLOOR_LABELS[label]:
        return FLOOR
    if instance < 0 and STRUCTURE_LABELS[label]:
        return STRUCTURE
    return OBJECT


@dataclass(frozen=True)
class Hit:
    """The first surface a ray hits.

    Attributes:
        point: ``(3,) float64`` world hit point, metres.
        distance: along the (unit) ray, metres.
        label: global label id of the surface.
        instance: object instance id (``Scene.instance_ids``), -1 = none.
        face: face index in the display mesh (-1 for voxel hits).
    """

    point: np.ndarray
    distance: float
    label: int
    instance: int = -1
    face: int = -1

    @property
    def label_name(self) -> str:
        return GLOBAL.names[self.label]

    @property
    def kind(self) -> str:
        return classify(self.label, self.instance)


def _unit_ray(origin, direction) -> tuple[np.ndarray, np.ndarray]:
    o = np.asarray(origin, np.float64).reshape(3)
    d = np.asarray(direction, np.float64).reshape(3)
    n = np.linalg.norm(d)
    if not (np.isfinite(o).all() and np.isfinite(d).all()) or n < 1e-12:
        raise ValueRangeError(f"pick ray: origin {o.tolist()} and direction {d.tolist()} must be finite, direction non-zero")
    return o, d / n


class MeshPicker:
    """Ray casts against a display mesh (trimesh's ray-triangle intersector, built lazily)."""

    def __init__(self, mesh: DisplayMesh):
        self.mesh = mesh
        self._tm = None

    def _trimesh(self):
        if self._tm is None:
            import trimesh

            self._tm = trimesh.Trimesh(self.mesh.vertices, self.mesh.faces, process=False)
        return self._tm

    def warm(self) -> None:
        """Build the acceleration structure now (it is built on the first cast otherwise)."""
        self._trimesh().ray.intersects_any(np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]]))

    def cast(self, origin, direction, hidden: np.ndarray | None = None) -> Hit | None:
        """First hit of the ray ``origin + t * direction`` (t > 0), skipping faces where
        ``hidden`` ``(F,) bool`` is set (faces the view does not draw); None for a miss."""
        o, d = _unit_ray(origin, direction)
        locs, _, tris = self._trimesh().ray.intersects_location(o[None], d[None], multiple_hits=hidden is not None)
        if len(tris) == 0:
            return None
        dist = (locs - o) @ d
        order = np.argsort(dist)
        for i in order:
            f = int(tris[i])
            if dist[i] <= 0 or (hidden is not None and hidden[f]):
                continue
            return Hit(locs[i].astype(np.float64), float(dist[i]), int(self.mesh.face_labels[f]), int(self.mesh.face_instances[f]), f)
        return None

    def heights_below(self, x: float, y: float, top: float) -> list[Hit]:
        """All hits of a vertical ray down from ``(x, y, top)``, highest first."""
        o, d = np.array([[x, y, top]], float), np.array([[0.0, 0.0, -1.0]])
        locs, _, tris = self._trimesh().ray.intersects_location(o, d, multiple_hits=True)
        hits = [Hit(p.astype(np.float64), float(top - p[2]), int(self.mesh.face_labels[t]), int(self.mesh.face_instances[t]), int(t))
                for p, t in zip(locs, tris)]
        return sorted(hits, key=lambda h: h.distance)


class OccupancyPicker:
    """Ray marching through the occupied voxels of an SSO (no mesh)."""

    def __init__(self, occ: SceneOccupancy, step: float | None = None):
        self.occ = occ
        self.step = step if step is not None else occ.voxel_size / 3.0

    def warm(self) -> None:
        pass

    def _segment(self, o: np.ndarray, d: np.ndarray) -> tuple[float, float] | None:
        lo, hi = self.occ.min_bound, self.occ.max_bound
        with np.errstate(divide="ignore", invalid="ignore"):
            t0, t1 = (lo - o) / d, (hi - o) / d
        tmin = np.nanmax(np.where(np.isfinite(t0), np.minimum(t0, t1), -np.inf))
        tmax = np.nanmin(np.where(np.isfinite(t1), np.maximum(t0, t1), np.inf))
        inside_slab = np.where(d == 0, (o >= lo) & (o <= hi), True)
        if not inside_slab.all() or tmax < max(tmin, 0.0):
            return None
        return max(tmin, 0.0), float(tmax)

    def cast(self, origin, direction, hidden: np.ndarray | None = None) -> Hit | None:
        """First occupied voxel along the ray (``hidden`` is ignored: voxels are all drawn)."""
        o, d = _unit_ray(origin, direction)
        seg = self._segment(o, d)
        if seg is None:
            return None
        t = np.arange(seg[0], seg[1] + self.step, self.step)
        pts = o + t[:, None] * d
        rows = self.occ.lookup(self.occ.voxel_of(pts))
        hit = np.flatnonzero(rows >= 0)
        if len(hit) == 0:
            return None
        k = int(hit[0])
        return Hit(pts[k], float(t[k]), int(self.occ.label[rows[k]]))

    def heights_below(self, x: float, y: float, top: float) -> list[Hit]:
        """Occupied voxels of the column under ``(x, y)``, highest first (at voxel tops)."""
        occ = self.occ
        ij = occ.voxel_of(np.array([x, y, occ.min_bound[2]]))
        col = (occ.index[:, 0] == ij[0]) & (occ.index[:, 1] == ij[1])
        rows = np.flatnonzero(col)
        hits = []
        for r in rows[np.argsort(-occ.index[rows, 2])]:
            z = float(occ.min_bound[2] + (occ.index[r, 2] + 1) * occ.voxel_size)
            if z <= top:
                hits.append(Hit(np.array([x, y, z]), top - z, int(occ.label[r])))
        return hits


Picker = MeshPicker | OccupancyPicker


def floor_height(picker: Picker, x: float, y: float, top: float, default: float) -> float:
    """Height of the floor under ``(x, y)``: the highest floor-labelled surface below ``top``,
    else the lowest surface, else ``default``."""
    hits = picker.heights_below(x, y, top)
    floors = [h for h in hits if h.kind == FLOOR]
    if floors:
        return float(floors[0].point[2])
    return float(hits[-1].point[2]) if hits else float(default)
