"""Signed-distance primitives and meshing, for building the mannequin's surface.

A body is a list of :class:`Primitive` solids (round cones, ellipsoids, rounded boxes), each
tied to the SMPL-X joint that drives it. Their smooth union is sampled on a regular grid
(:func:`sample_sdf`, each primitive only inside its own bounding box) and meshed by marching
cubes (:func:`mesh_sdf`), which gives one closed, manifold surface; :func:`decimate` brings
it down to a target vertex count. Distances are in metres; negative inside.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

#: Maps points (N, 3) to the SMPL-X joint index (N,) that drives them.
Labeller = Callable[[np.ndarray], np.ndarray]


def sdf_round_cone(p: np.ndarray, a: np.ndarray, b: np.ndarray, ra: float, rb: float) -> np.ndarray:
    """Exact distance from points ``p`` (N, 3) to the round cone from ``a`` (radius ``ra``)
    to ``b`` (radius ``rb``): the convex hull of two spheres. Returns (N,)."""
    ba = b - a
    l2 = float(ba @ ba)
    rr = ra - rb
    a2 = l2 - rr * rr
    pa = p - a
    y = pa @ ba
    z = y - l2
    x2 = np.sum((pa * l2 - y[:, None] * ba) ** 2, axis=1)
    y2 = y * y * l2
    z2 = z * z * l2
    k = np.sign(rr) * rr * rr * x2
    near_b = np.sign(z) * a2 * z2 > k
    near_a = np.sign(y) * a2 * y2 < k
    d_side = (np.sqrt(np.maximum(x2 * a2 / l2, 0.0)) + y * rr) / l2 - ra
    d_b = np.sqrt(x2 + z2) / l2 - rb
    d_a = np.sqrt(x2 + y2) / l2 - ra
    return np.where(near_b, d_b, np.where(near_a, d_a, d_side))


def sdf_ellipsoid(p: np.ndarray, center: np.ndarray, radii: np.ndarray, rotation: np.ndarray | None = None) -> np.ndarray:
    """Approximate (bound-preserving) distance to an ellipsoid. ``rotation`` (3, 3) maps the
    ellipsoid's axes to the world (columns). Returns (N,)."""
    q = p - center
    if rotation is not None:
        q = q @ rotation
    k0 = np.linalg.norm(q / radii, axis=1)
    k1 = np.linalg.norm(q / (radii * radii), axis=1)
    return k0 * (k0 - 1.0) / np.maximum(k1, 1e-12)


def sdf_round_box(p: np.ndarray, center: np.ndarray, half: np.ndarray, radius: float, rotation: np.ndarray | None = None) -> np.ndarray:
    """Exact distance to a box of half-extents ``half`` with edges rounded by ``radius``
    (the rounding stays inside ``half``). Returns (N,)."""
    q = p - center
    if rotation is not None:
        q = q @ rotation
    q = np.abs(q) - (half - radius)
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    inside = np.minimum(q.max(axis=1), 0.0)
    return outside + inside - radius


def smooth_union(d1: np.ndarray, d2: np.ndarray, k: float) -> np.ndarray:
    """Polynomial smooth minimum: the union of two solids with a fillet of size ``k`` (m)."""
    if k <= 0:
        return np.minimum(d1, d2)
    h = np.clip(0.5 + 0.5 * (d2 - d1) / k, 0.0, 1.0)
    return d2 + (d1 - d2) * h - k * h * (1.0 - h)


@dataclass(frozen=True)
class Primitive:
    """One solid of the body.

    Attributes:
        kind: ``round_cone`` (params a, b, ra, rb), ``ellipsoid`` (center, radii, rotation)
            or ``round_box`` (center, half, radius, rotation).
        params: keyword arguments of the matching ``sdf_*`` function (without ``p``).
        joint: SMPL-X joint that drives the solid's surface.
        blend: fillet size with the solids before it, metres.
        labeller: optional per-point joint choice (e.g. the torso split by height).
    """

    kind: str
    params: dict
    joint: int
    blend: float = 0.02
    labeller: Labeller | None = field(default=None, compare=False)

    def sdf(self, p: np.ndarray) -> np.ndarray:
        return _SDF[self.kind](p, **self.params)

    def labels(self, p: np.ndarray) -> np.ndarray:
        if self.labeller is None:
            return np.full(len(p), self.joint, dtype=np.int64)
        return self.labeller(p)

    def bounds(self) -> np.ndarray:
        """(2, 3) axis-aligned box holding the solid."""
        k = self.kind
        if k == "round_cone":
            a, b = np.asarray(self.params["a"]), np.asarray(self.params["b"])
            ra, rb = self.params["ra"], self.params["rb"]
            return np.stack([np.minimum(a - ra, b - rb), np.maximum(a + ra, b + rb)])
        half = np.asarray(self.params["radii" if k == "ellipsoid" else "half"], dtype=float)
        rot = self.params.get("rotation")
        if rot is not None:
            half = np.abs(np.asarray(rot)) @ half
        c = np.asarray(self.params["center"], dtype=float)
        return np.stack([c - half, c + half])


_SDF = {"round_cone": sdf_round_cone, "ellipsoid": sdf_ellipsoid, "round_box": sdf_round_box}


@dataclass(frozen=True)
class Grid:
    """A regular sampling grid: ``values[i, j, k]`` at ``origin + spacing * (i, j, k)``."""

    values: np.ndarray
    origin: np.ndarray
    spacing: float

    def axis(self, dim: int) -> np.ndarray:
        return self.origin[dim] + self.spacing * np.arange(self.values.shape[dim])


def sample_sdf(primitives: list[Primitive], bounds: np.ndarray, spacing: float, floor_y: float | None = None) -> Grid:
    """Sample the smooth union of ``primitives`` on a grid covering ``bounds`` (2, 3).

    Each primitive is evaluated only inside its bounding box grown by a margin; elsewhere the
    field keeps a positive value (outside). ``floor_y`` cuts everything below that height
    (flat soles).
    """
    origin = np.floor(bounds[0] / spacing) * spacing - 2 * spacing
    shape = tuple(int(n) for n in np.ceil((bounds[1] - origin) / spacing) + 3)
    values = np.full(shape, 1.0, dtype=np.float64)
    axes = [origin[d] + spacing * np.arange(shape[d]) for d in range(3)]
    for prim in primitives:
        lo, hi = prim.bounds()
        margin = prim.blend + 3 * spacing
        sl = tuple(slice(*np.searchsorted(axes[d], [lo[d] - margin, hi[d] + margin])) for d in range(3))
        pts = np.stack(np.meshgrid(*(axes[d][sl[d]] for d in range(3)), indexing="ij"), axis=-1)
        d = prim.sdf(pts.reshape(-1, 3)).reshape(pts.shape[:3])
        values[sl] = smooth_union(values[sl], d, prim.blend)
    if floor_y is not None:
        values = np.maximum(values, floor_y - axes[1][None, :, None])
    return Grid(values=values.astype(np.float32), origin=origin, spacing=spacing)


def evaluate(primitives: list[Primitive], points: np.ndarray) -> np.ndarray:
    """Distance of ``points`` (N, 3) to each primitive: (N, P)."""
    return np.stack([prim.sdf(points) for prim in primitives], axis=1)


def mesh_sdf(grid: Grid) -> tuple[np.ndarray, np.ndarray]:
    """Zero level set of ``grid`` by marching cubes: vertices (V, 3) float64, faces (F, 3)
    int64, outward-facing, merged so the surface is closed."""
    import pyvista as pv

    image = pv.ImageData(dimensions=grid.values.shape, spacing=(grid.spacing,) * 3, origin=tuple(grid.origin))
    image.point_data["sdf"] = grid.values.ravel(order="F")
    surf = image.contour([0.0], scalars="sdf", method="marching_cubes").clean().triangulate()
    return _poly_arrays(surf)


def smooth_and_decimate(vertices: np.ndarray, faces: np.ndarray, target_vertices: int, smooth_iterations: int = 20) -> tuple[np.ndarray, np.ndarray]:
    """Taubin-smooth (volume preserving) then quadric-decimate to about ``target_vertices``."""
    import pyvista as pv

    surf = pv.PolyData.from_regular_faces(vertices, np.asarray(faces))
    if smooth_iterations:
        surf = surf.smooth_taubin(n_iter=smooth_iterations, pass_band=0.05)
    reduction = 1.0 - target_vertices / surf.n_points
    if reduction > 0:
        surf = surf.decimate(reduction, volume_preservation=True).clean().triangulate()
    return _poly_arrays(surf)


def _poly_arrays(surf) -> tuple[np.ndarray, np.ndarray]:
    vertices = np.asarray(surf.points, dtype=np.float64)
    faces = np.asarray(surf.faces).reshape(-1, 4)[:, 1:].astype(np.int64)
    if signed_volume(vertices, faces) < 0:
        faces = faces[:, ::-1].copy()
    return vertices, faces


def signed_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Volume enclosed by a closed triangle mesh (positive when faces point outward)."""
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)
