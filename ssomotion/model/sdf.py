"""A signed distance field of a scene, from its semantic occupancy, for scene guidance.

The SSO holds the scene's *surface* voxels. :meth:`SceneSDF.from_occupancy` makes them
solid, fills the cavities they enclose (closed furniture shells become solid; classes that
close a room from above, like the ceiling, are left out of the filling so a room's air is
never filled), and takes two exact Euclidean distance transforms (the ``edt`` package,
Felzenszwalb-Huttenlocher in float32, both cores: 0.15 s for the demo room's padded
172 x 147 x 86 grid against scipy's 0.57 s, the distances equal to 2e-6 voxel):

    sdf = +(distance from an empty voxel centre to the nearest solid centre - voxel / 2)
          -(distance from a solid voxel centre to the nearest empty centre - voxel / 2)

in metres, so the zero level sits on the faces between solid and empty voxels. The grid is
padded with empty voxels so that the outside of the scene is positive.

:meth:`SceneSDF.query` samples it at world points with trilinear interpolation
(``grid_sample``, border clamping), differentiable in the points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import torch
import torch.nn.functional as F
from scipy import ndimage
from torch import Tensor

from ssomotion.errors import ValueRangeError
from ssomotion.occupancy.sso import SceneOccupancy
from ssomotion.semantics.vocab import GLOBAL

#: Classes left out of the cavity filling: they close a room from above.
UNFILLED_CLASSES: tuple[str, ...] = ("ceiling",)


@dataclass(eq=False)
class SceneSDF:
    """Signed distances at voxel centres.

    Attributes:
        values: ``(X, Y, Z) float32`` metres (negative inside).
        origin: ``(3,) float64`` world position of the centre of voxel (0, 0, 0).
        voxel_size: metres.
    """

    values: np.ndarray
    origin: np.ndarray
    voxel_size: float
    _cache: dict = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        self.values = np.ascontiguousarray(self.values, dtype=np.float32)
        self.origin = np.asarray(self.origin, dtype=np.float64).reshape(3)
        if self.values.ndim != 3 or min(self.values.shape) < 2:
            raise ValueRangeError(f"SDF grid must be 3-D with at least 2 voxels per axis, got shape {self.values.shape}")

    @classmethod
    def from_occupancy(cls, occ: SceneOccupancy, fill_cavities: bool = True, pad: int = 8,
                       unfilled: tuple[str, ...] = UNFILLED_CLASSES) -> "SceneSDF":
        """SDF of ``occ`` (see the module docstring); ``pad`` empty voxels on every side."""
        labels, _ = occ.dense()
        labels = np.pad(labels, pad)
        solid = labels > 0
        if fill_cavities:
            closing = solid & ~np.isin(labels, [GLOBAL.id_of(n) for n in unfilled])
            solid |= ndimage.binary_fill_holes(closing)
        return cls(signed_distance(solid, occ.voxel_size), occ.min_bound + (0.5 - pad) * occ.voxel_size, occ.voxel_size)

    @property
    def shape(self) -> tuple[int, int, int]:
        return tuple(self.values.shape)  # type: ignore[return-value]

    def grid(self, device: torch.device | str = "cpu", dtype: torch.dtype = torch.float32) -> Tensor:
        """The values as ``(1, 1, Z, Y, X)`` for ``grid_sample`` (cached per device/dtype)."""
        key = (str(device), dtype)
        if key not in self._cache:
            self._cache[key] = torch.as_tensor(self.values).permute(2, 1, 0)[None, None].to(device=device, dtype=dtype).contiguous()
        return self._cache[key]

    def query(self, points: Tensor) -> Tensor:
        """Trilinear SDF at world points ``(..., 3)`` -> ``(...)`` metres (differentiable).

        Outside the grid the border value is used (the grid is padded, so it is positive).
        """
        lead = points.shape[:-1]
        g = self.grid(points.device, points.dtype)
        origin = torch.as_tensor(self.origin, dtype=points.dtype, device=points.device)
        extent = torch.as_tensor([(n - 1) * self.voxel_size for n in self.shape], dtype=points.dtype, device=points.device)
        u = 2 * (points.reshape(1, -1, 1, 1, 3) - origin) / extent - 1  # (x, y, z) -> (W, H, D)
        out = F.grid_sample(g, u, mode="bilinear", padding_mode="border", align_corners=True)
        return out.reshape(lead)

    def query_np(self, points: np.ndarray) -> np.ndarray:
        """:meth:`query` on numpy points ``(..., 3)`` -> ``(...) float64``."""
        with torch.no_grad():
            return self.query(torch.as_tensor(np.asarray(points), dtype=torch.float64)).numpy()


#: A bound on how much the trilinear SDF changes per metre a point moves: along each axis
#: neighbouring voxel centres differ by at most a voxel (a distance field is 1-Lipschitz),
#: so each component of the interpolant's gradient is at most 1.
SDF_LIPSCHITZ = math.sqrt(3.0)


class NearSurface:
    """Depth of moving points in a :class:`SceneSDF`, sampled only where it can be non-zero.

    An optimisation that moves a body a little per iteration asks for the depth of the same
    points again and again; most of them are far from every surface, where the depth is 0
    and has no gradient. This keeps a mask of the points nearer than ``margin`` (m) to a
    surface, found by one unbatched query, and samples (and differentiates) only those. The
    mask is found again as soon as any point has moved ``(margin + tol) / SDF_LIPSCHITZ``
    since it was, so no point left out can have reached a depth above ``tol``: the depths
    are the full query's. Measured on the flagship sit's refinement window: 13 % of the
    points are within 0.3 m of the furniture.

    Args:
        sdf: the scene's SDF.
        tol: depth (m) under which a point counts 0 (``ReLU(depth - tol)``).
        margin: m; points farther than this from a surface are not sampled.
    """

    def __init__(self, sdf: SceneSDF, tol: float = 0.0, margin: float = 0.2):
        if margin <= 0 or tol < 0:
            raise ValueRangeError(f"NearSurface needs margin > 0 and tol >= 0, got {margin}, {tol}")
        self.sdf, self.tol, self.margin = sdf, float(tol), float(margin)
        self._limit = (self.margin + self.tol) / SDF_LIPSCHITZ
        self._ref: Tensor | None = None
        self._near: Tensor | None = None
        self.checks = 0  # how often the mask was found (for tests and profiling)

    def depth(self, points: Tensor) -> Tensor:
        """``ReLU(-sdf(points) - tol)`` of ``points (..., 3)`` -> ``(...)`` m, differentiable."""
        with torch.no_grad():
            p = points.detach()
            if self._ref is None or self._ref.shape != p.shape or (p - self._ref).norm(dim=-1).max() > self._limit:
                self._near = self.sdf.query(p) < self.margin
                self._ref = p.clone()
                self.checks += 1
        near = self._near
        out = points.new_zeros(points.shape[:-1])
        if bool(near.any()):
            out = out.masked_scatter(near, torch.relu(-self.sdf.query(points[near]) - self.tol))
        return out


def signed_distance(solid: np.ndarray, voxel_size: float) -> np.ndarray:
    """``(X, Y, Z) float32`` signed distance in metres of a boolean solid grid (see module)."""
    if solid.all() or not solid.any():
        raise ValueRangeError("SDF: the occupancy grid is all solid or all empty")
    import edt  # exact, float32; black_border=False: beyond the grid is neither solid nor empty

    threads = max(1, min(2, torch.get_num_threads()))
    outside = edt.edt(~solid, black_border=False, parallel=threads)
    inside = edt.edt(solid, black_border=False, parallel=threads)
    return np.where(solid, np.float32(0.5) - inside, outside - np.float32(0.5)) * np.float32(voxel_size)
