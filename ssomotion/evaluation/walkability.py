"""Walkable floor for drawing episodes (metres): :class:`FootprintWalkable` is a procedural
room's walkable floor from its exact geometry (inside the floor rectangle at least the
agent radius from the walls and farther than it from every furniture footprint, so the
procedural benchmark does not change with the navigation code), a predicate
``(N, 2) -> (N,) bool`` (a :data:`WalkableFn`); :func:`polygon_signed_distance` gives the
``(N,)`` signed distance of points to a convex polygon (negative inside); and
:class:`WalkableRaster` rasterises any walkable predicate (or an object with
``is_walkable``, e.g. a navigation ``WalkableMap``) on a grid with its 4-connected regions,
for the samplers' one-region checks.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
from scipy import ndimage

from ssomotion.errors import ValueRangeError
from ssomotion.evaluation.metrics import as_walkable
from ssomotion.scene.scene import Scene


WalkableFn = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True, eq=False)
class FootprintWalkable:
    """Walkable floor of a procedural room from its exact geometry (``Scene.meta``): inside
    the floor rectangle at least ``radius`` from the walls, and farther than ``radius`` from
    every furniture footprint. Used to draw the procedural benchmark's episodes, so they do
    not change with the navigation code. ``__call__(xy (N, 2)) -> (N,) bool``."""

    floor: np.ndarray  # (2, 2) [lo, hi]
    footprints: tuple[np.ndarray, ...]  # each (k, 2), convex
    radius: float

    @classmethod
    def of(cls, scene: Scene, radius: float) -> "FootprintWalkable":
        if "floor" not in scene.meta or "footprints" not in scene.meta:
            raise ValueRangeError(f"scene {scene.name!r} is not a procedural room (no floor / footprints in its meta)")
        fps = tuple(np.asarray(f["footprint"], float) for f in scene.meta["footprints"])
        return cls(np.asarray(scene.meta["floor"], float), fps, float(radius))

    def __call__(self, xy: np.ndarray) -> np.ndarray:
        p = np.asarray(xy, float).reshape(-1, 2)
        lo, hi = self.floor
        ok = np.all((p >= lo + self.radius) & (p <= hi - self.radius), axis=1)
        for poly in self.footprints:
            ok &= polygon_signed_distance(p, poly) > self.radius
        return ok


def polygon_signed_distance(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """``(N,)`` signed distance (metres, negative inside) from ``points (N, 2)`` to the convex
    polygon ``poly (k, 2)`` (either winding)."""
    p = np.asarray(points, float)
    a = np.asarray(poly, float)
    b = np.roll(a, -1, axis=0)
    ab = b - a  # (k, 2)
    t = np.clip(np.einsum("nkd,kd->nk", p[:, None] - a, ab) / np.einsum("kd,kd->k", ab, ab), 0.0, 1.0)
    closest = a + t[..., None] * ab  # (n, k, 2)
    dist = np.linalg.norm(p[:, None] - closest, axis=-1).min(axis=1)
    cross = ab[:, 0] * (p[:, None, 1] - a[:, 1]) - ab[:, 1] * (p[:, None, 0] - a[:, 0])  # (n, k)
    inside = np.all(cross >= 0, axis=1) | np.all(cross <= 0, axis=1)
    return np.where(inside, -dist, dist)


@dataclass(frozen=True, eq=False)
class WalkableRaster:
    """A walkable predicate rasterised on a grid, with its connected regions.

    Attributes:
        mask: ``(nx, ny) bool``, cell (i, j) centred at ``origin + (i, j) * cell``.
        regions: ``(nx, ny) int32`` connected-region id (0 = not walkable; 4-connectivity).
        origin: ``(2,)`` centre of cell (0, 0), metres.
        cell: cell size, metres.
    """

    mask: np.ndarray
    regions: np.ndarray
    origin: np.ndarray
    cell: float

    @classmethod
    def of(cls, is_walkable: WalkableFn, lo: Sequence[float], hi: Sequence[float], cell: float = 0.05) -> "WalkableRaster":
        """Rasterise ``is_walkable`` (a predicate or an object with ``is_walkable``) over the
        box ``[lo, hi]`` (``(2,)`` each, metres)."""
        is_walkable = as_walkable(is_walkable)
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        n = np.maximum(np.ceil((hi - lo) / cell).astype(int), 1)
        origin = lo + cell / 2
        ii, jj = np.meshgrid(np.arange(n[0]), np.arange(n[1]), indexing="ij")
        xy = origin + np.stack([ii, jj], -1).reshape(-1, 2) * cell
        mask = np.asarray(is_walkable(xy), bool).reshape(n[0], n[1])
        regions, _ = ndimage.label(mask)
        return cls(mask, regions.astype(np.int32), origin, float(cell))

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """``(xmin, xmax, ymin, ymax)`` of the cells' outer edges (for ``imshow``)."""
        lo = self.origin - self.cell / 2
        hi = lo + np.array(self.mask.shape) * self.cell
        return (float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]))

    def region_of(self, xy: np.ndarray) -> np.ndarray:
        """``(N,) int32`` region id of points ``(N, 2)`` (0 outside the grid or not walkable)."""
        ij = np.round((np.asarray(xy, float).reshape(-1, 2) - self.origin) / self.cell).astype(int)
        ok = np.all((ij >= 0) & (ij < np.array(self.mask.shape)), axis=1)
        out = np.zeros(len(ij), np.int32)
        out[ok] = self.regions[ij[ok, 0], ij[ok, 1]]
        return out

    def largest_region(self) -> int:
        counts = np.bincount(self.regions.ravel())
        counts[0] = 0
        return int(counts.argmax()) if counts.sum() else 0
