"""How deep a point is inside a scene: into its furniture and walls, and under its floor.

The one penetration measure of the project (ours; the paper's DIMOS metrics in
:mod:`ssomotion.evaluation.metrics` stay beside it, unchanged). For points ``(N, 3)`` in
the world frame (Z up, metres) :meth:`PenetrationMeasure.depths` gives two ``(N,)`` depths
in metres, 0 outside:

* **Objects** (everything but the floor: furniture, walls, ...).
  - *Sign from a solid, never from ray parity* (scans and catalogue models are not
    watertight): the solid is the SSO shell plus the free space it encloses (6-connected
    flood fill from outside, :func:`object_solid`), without the floor's voxels and what lies
    below the floor. Its voxel signed distance ``phi`` (negative inside) orients space.
  - *Distance to the real surface* where a mesh exists: a BVH closest-point query
    (open3d ``RaycastingScene``) over the non-floor triangles gives the nearest surface
    point ``q`` and the distance ``|p - q|``; ``p`` is inside when it lies on the solid's side
    of ``q``: ``phi(p) < phi(q)``. Open, duplicated and self-intersecting faces keep this
    defined: the BVH needs triangles only, the solid needs voxels only.
  - *SSO only*: the depth is ``-phi(p) - voxel / 2`` (the surface is taken at the centre of
    the shell voxels, ± half a voxel).
* **Floor**: a half-space below :attr:`floor` (:func:`ssomotion.penetration.floor.find_floor`):
  ``max(floor - z, 0)``; 0 everywhere when no floor was found (:attr:`note` says so).

A vertex *penetrates* when its depth exceeds :attr:`PenetrationConfig.tolerance` (1 cm), so
a body standing on the floor, soles resting on it, reads 0.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from ssomotion.occupancy.sso import SceneOccupancy
from ssomotion.penetration.floor import Floor, find_floor
from ssomotion.scene.scene import Scene
from ssomotion.semantics.groups import CEILING_CLASSES, FLOOR_CLASSES, label_mask

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PenetrationConfig:
    """Settings of the penetration measure (ours).

    Attributes:
        tolerance: depth up to which a point counts as touching, not penetrating, metres.
        pad: empty voxels around the solid grid, so its outside is empty.
        band: points with ``phi(p)`` at or above this many voxels are outside without a BVH
            query (the real surface lies inside the solid's voxels).
        internal: a triangle whose centre has ``phi`` below minus this many voxels is inside
            the solid, not on its surface (a surface voxel's points have ``phi >= -1`` voxel).
    """

    tolerance: float = 0.01
    pad: int = 2
    band: float = 1.0
    internal: float = 1.0


DEFAULT_PENETRATION = PenetrationConfig()


def object_solid(occ: SceneOccupancy, floor: float | None, pad: int = DEFAULT_PENETRATION.pad) -> tuple[np.ndarray, np.ndarray]:
    """The object solid of ``occ``: ``(solid (X, Y, Z) bool, origin (3,))`` with ``origin``
    the world centre of voxel (0, 0, 0) of the padded grid.

    Every occupied voxel plus the free voxels not 6-connected to the outside (ceiling
    classes do not close the fill, so a room's air stays free), then without the floor-class
    voxels and the voxels whose centre lies below ``floor`` (metres; None: none removed).
    """
    labels = np.pad(occ.dense()[0], pad)
    solid = labels > 0
    closing = solid & ~label_mask(CEILING_CLASSES)[labels]
    solid |= ndimage.binary_fill_holes(closing)  # default structure: 6-connected
    solid &= ~label_mask(FLOOR_CLASSES)[labels]
    origin = occ.min_bound + (0.5 - pad) * occ.voxel_size
    if floor is not None:
        zc = origin[2] + np.arange(solid.shape[2]) * occ.voxel_size
        solid[:, :, zc < floor] = False
    return solid, origin


class _VoxelSDF:
    """Trilinear samples of a voxel signed distance grid (numpy; border clamped)."""

    def __init__(self, values: np.ndarray, origin: np.ndarray, voxel_size: float):
        self.values = values.astype(np.float32)
        self.origin = np.asarray(origin, np.float64)
        self.voxel_size = float(voxel_size)

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """``(N,) float64`` at ``points (N, 3)``."""
        u = (np.asarray(points, np.float64) - self.origin) / self.voxel_size
        return ndimage.map_coordinates(self.values, u.T, order=1, mode="nearest")


class _SurfaceBVH:
    """Closest points on a triangle soup (open3d ``RaycastingScene``), built on first use
    and not pickled (rebuilt in a worker process)."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        self.vertices = np.ascontiguousarray(vertices, np.float32)
        self.faces = np.ascontiguousarray(faces, np.uint32)
        self._scene = None

    def __getstate__(self):
        return {"vertices": self.vertices, "faces": self.faces, "_scene": None}

    def closest(self, points: np.ndarray) -> np.ndarray:
        """``(N, 3) float64`` nearest surface points of ``points (N, 3)``."""
        import open3d as o3d

        if self._scene is None:
            scene = o3d.t.geometry.RaycastingScene()
            scene.add_triangles(o3d.core.Tensor(self.vertices), o3d.core.Tensor(self.faces))
            self._scene = scene
        q = o3d.core.Tensor(np.ascontiguousarray(points, np.float32))
        return self._scene.compute_closest_points(q)["points"].numpy().astype(np.float64)


def _surface_bvh(scene: Scene, phi: _VoxelSDF, config: PenetrationConfig) -> _SurfaceBVH | None:
    """The BVH of ``scene``'s surface triangles: not floor, not internal (module docstring)."""
    import trimesh

    faces = np.asarray(scene.faces)[~label_mask(FLOOR_CLASSES)[scene.face_label_array()]]
    if not len(faces):
        return None
    used = np.unique(faces)
    remap = np.full(len(scene.vertices), -1, np.int64)
    remap[used] = np.arange(len(used))
    v, f = trimesh.remesh.subdivide_to_size(np.asarray(scene.vertices, np.float64)[used], remap[faces],
                                            max_edge=2 * phi.voxel_size, max_iter=12)
    keep = phi(v[f].mean(1)) >= -config.internal * phi.voxel_size
    return _SurfaceBVH(v, f[keep]) if keep.any() else None


class PenetrationMeasure:
    """Depth of points into a scene's objects and under its floor (module docstring).

    Build with :meth:`of_scene`. Attributes: ``floor`` (:class:`Floor`), ``kind`` (how the
    object depth is measured, for read-outs), ``config``.
    """

    def __init__(self, floor: Floor, phi: _VoxelSDF | None, bvh: _SurfaceBVH | None,
                 config: PenetrationConfig = DEFAULT_PENETRATION):
        self.floor, self.phi, self.bvh, self.config = floor, phi, bvh, config

    @classmethod
    def of_scene(cls, occ: SceneOccupancy, scene: Scene | None = None,
                 config: PenetrationConfig = DEFAULT_PENETRATION) -> "PenetrationMeasure":
        """The measure of a scene given by its SSO and, when it has one, its mesh."""
        from ssomotion.model.sdf import signed_distance

        floor = find_floor(occ, scene)
        solid, origin = object_solid(occ, floor.height, config.pad)
        phi = _VoxelSDF(signed_distance(solid, occ.voxel_size), origin, occ.voxel_size) if solid.any() else None
        bvh = None
        if scene is not None and phi is not None:
            bvh = _surface_bvh(scene, phi, config)
        return cls(floor, phi, bvh, config)

    def warm(self) -> "PenetrationMeasure":
        """Build the surface BVH now (it is built on first use otherwise; a viewer calls this
        on its loading thread so the first query of a frame does not stall). Returns self."""
        if self.bvh is not None:
            self.bvh.closest(np.zeros((1, 3)))
        return self

    @property
    def kind(self) -> str:
        """``"mesh distance"`` or ``"SSO voxels"`` (how object depth is measured)."""
        return "mesh distance" if self.bvh is not None else "SSO voxels"

    @property
    def note(self) -> str:
        """A one-line remark for read-outs (``"no floor found; floor penetration off"``), or ""."""
        return self.floor.note

    def object_depth(self, points: np.ndarray) -> np.ndarray:
        """``(N,) float32`` metres of ``points (N, 3)`` inside the objects (0 outside)."""
        p = np.asarray(points, np.float64).reshape(-1, 3)
        out = np.zeros(len(p), np.float32)
        if self.phi is None or not len(p):
            return out
        phi_p = self.phi(p)
        near = np.nonzero(phi_p < self.config.band * self.phi.voxel_size)[0]
        if not len(near):
            return out
        if self.bvh is None:
            out[near] = np.maximum(-phi_p[near] - 0.5 * self.phi.voxel_size, 0.0)
            return out
        q = self.bvh.closest(p[near])
        inside = phi_p[near] < self.phi(q)
        out[near] = np.where(inside, np.linalg.norm(p[near] - q, axis=1), 0.0)
        return out

    def floor_depth(self, points: np.ndarray) -> np.ndarray:
        """``(N,) float32`` metres of ``points (N, 3)`` below the floor (0 above, or no floor)."""
        p = np.asarray(points, np.float64).reshape(-1, 3)
        if self.floor.height is None:
            return np.zeros(len(p), np.float32)
        return np.maximum(self.floor.height - p[:, 2], 0.0).astype(np.float32)

    def depths(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(objects (N,), floor (N,))`` float32 depths in metres of ``points (N, 3)``."""
        return self.object_depth(points), self.floor_depth(points)


__all__ = ["PenetrationConfig", "DEFAULT_PENETRATION", "PenetrationMeasure", "object_solid"]
