"""Bi-directional tri-plane RGB-Depth-Semantic maps around the body.

Each of the six half-axes of the body-centred sensor grid is marched outward from its
centre slice; the occupied sensor nearest that slice gives the pixel's depth (sensor steps
from the slice times the spacing, metres), colour and label. An empty ray has depth
``empty_depth`` steps (51 = 2.04 m), RGB 0 and label 0. Sensors take the voxel they fall
in (``floor``; the official ``grid_sample(mode="nearest", align_corners=True)`` gives the
same voxel except exactly on voxel faces), and nothing outside the scene.

Planes (row 0 = top, or forward for the horizontal maps):

========  ====================================  =========  ============================
name      looks                                 shape      rows / cols
========  ====================================  =========  ============================
neg_x     to the body's left, from x = 0        (81, 101)  z (top first) / y
pos_x     to the body's right, from x = 0       (81, 101)  z (top first) / y
neg_y     behind, from y = 0                    (81, 101)  z (top first) / x
pos_y     in front, from y = 0                  (81, 101)  z (top first) / x
down      down from 0.4 m above the pelvis      (101, 101) y (forward first) / x
up        up from the pelvis slice (ceiling)    (101, 101) y (forward first) / x
========  ====================================  =========  ============================

The first five feed the model (:data:`MODEL_PLANES`); ``up`` is computed and shown but,
as in the paper, kept out of the model input.

Two implementations give identical output: :func:`triplane_dense` looks up all sensors and
marches the full grid (the reference); :func:`triplane_fast` only touches the occupied
voxels in the columns the sensor grid covers.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ssomotion.occupancy import kernels
from ssomotion.occupancy.config import DEFAULT_GRID, SensorGridConfig
from ssomotion.occupancy.frame import BodyFrame, sensor_points, sensor_world_xy, sensor_world_z
from ssomotion.occupancy.sso import SceneOccupancy

PLANES = ("neg_x", "pos_x", "neg_y", "pos_y", "down", "up")
MODEL_PLANES = PLANES[:5]
CHANNELS = ("depth", "rgb", "label")


class _PlaneSpec(NamedTuple):
    axis: int  # marched sensor axis (0 = x, 1 = y, 2 = z)
    sign: int  # -1 marches toward lower indices, +1 toward higher
    start: str  # "center" or "down_start"


_SPECS = {
    "neg_x": _PlaneSpec(0, -1, "center"),
    "pos_x": _PlaneSpec(0, +1, "center"),
    "neg_y": _PlaneSpec(1, -1, "center"),
    "pos_y": _PlaneSpec(1, +1, "center"),
    "down": _PlaneSpec(2, -1, "down_start"),
    "up": _PlaneSpec(2, +1, "center"),
}


def _start_index(spec: _PlaneSpec, grid: SensorGridConfig) -> int:
    return grid.down_start if spec.start == "down_start" else grid.center[spec.axis]


@dataclass(frozen=True)
class PlaneMap:
    """One plane: ``depth (H, W) float32`` metres, ``rgb (H, W, 3) uint8``, ``label (H, W) int32``."""

    depth: np.ndarray
    rgb: np.ndarray
    label: np.ndarray

    def equals(self, other: "PlaneMap") -> bool:
        return (np.array_equal(self.depth, other.depth) and np.array_equal(self.rgb, other.rgb)
                and np.array_equal(self.label, other.label))


@dataclass(frozen=True)
class TriPlaneMaps:
    """The six planes of one body frame (labels are global vocabulary ids)."""

    planes: dict[str, PlaneMap]
    frame: BodyFrame
    grid: SensorGridConfig = DEFAULT_GRID

    def __getitem__(self, name: str) -> PlaneMap:
        return self.planes[name]

    def equals(self, other: "TriPlaneMaps") -> bool:
        return all(self.planes[p].equals(other.planes[p]) for p in PLANES)

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Flat dict ``{plane}_{depth|rgb|label}`` of the six planes."""
        out = {}
        for p in PLANES:
            m = self.planes[p]
            out[f"{p}_depth"], out[f"{p}_rgb"], out[f"{p}_label"] = m.depth, m.rgb, m.label
        return out


# ---------------------------------------------------------------------------- shared
def _voxel_columns(occ: SceneOccupancy, frame: BodyFrame, grid: SensorGridConfig):
    """Voxel x/y index of every sensor column ``(X, Y) int64`` and voxel z of every sensor
    layer ``(Z,) int64`` (the sensor grid only rotates about z, so the lookup factorises)."""
    nx, ny, nz = grid.shape
    wx, wy = sensor_world_xy(frame, np.arange(nx)[:, None], np.arange(ny)[None, :], grid)
    wz = sensor_world_z(frame, np.arange(nz), grid)
    vs, lo = occ.voxel_size, occ.min_bound
    vx = np.floor((wx - lo[0]) / vs).astype(np.int64)
    vy = np.floor((wy - lo[1]) / vs).astype(np.int64)
    vz = np.floor((wz - lo[2]) / vs).astype(np.int64)
    return vx, vy, vz


def _finish(res_depth: np.ndarray, res_rgb: np.ndarray, res_label: np.ndarray, grid: SensorGridConfig) -> PlaneMap:
    """March results indexed ``[u, v]`` (the two non-marched axes in x, y, z order) to the
    image layout: rows = the second axis reversed (top / forward first), cols = the first."""
    return PlaneMap(
        depth=np.ascontiguousarray((res_depth.T[::-1] * np.float64(grid.spacing)).astype(np.float32)),
        rgb=np.ascontiguousarray(res_rgb.transpose(1, 0, 2)[::-1]),
        label=np.ascontiguousarray(res_label.T[::-1]),
    )


# ---------------------------------------------------------------------------- dense
def triplane_dense(occ: SceneOccupancy, frame: BodyFrame, grid: SensorGridConfig = DEFAULT_GRID) -> TriPlaneMaps:
    """Reference: sample all ``X*Y*Z`` sensors by nearest voxel, then march every ray."""
    rows = occ.lookup(occ.voxel_of(sensor_points(frame, grid)))  # (X, Y, Z), -1 = empty / outside
    # row -1 (empty / outside) picks the appended all-zero entry
    label = np.append(occ.label, np.int32(0))[rows]
    rgb = np.concatenate([occ.rgb, np.zeros((1, 3), np.uint8)])[rows]
    planes = {name: _march_dense(label, rgb, _SPECS[name], grid) for name in PLANES}
    return TriPlaneMaps(planes, frame, grid)


def _march_dense(label: np.ndarray, rgb: np.ndarray, spec: _PlaneSpec, grid: SensorGridConfig) -> PlaneMap:
    """March the full sensor grid along ``spec.axis`` from its start slice (official rule:
    weight occupied sensors by their closeness to the slice and take the arg-max)."""
    c = _start_index(spec, grid)
    lab = np.moveaxis(label, spec.axis, -1)
    col = np.moveaxis(rgb, spec.axis, -2)
    if spec.sign < 0:
        seg_lab, seg_rgb = lab[..., : c + 1], col[..., : c + 1, :]
        closeness = np.arange(1, c + 2)  # index c is closest
    else:
        seg_lab, seg_rgb = lab[..., c:], col[..., c:, :]
        closeness = np.arange(seg_lab.shape[-1], 0, -1)  # index c (local 0) is closest
    weight = (seg_lab > 0) * closeness
    arg = weight.argmax(-1)
    any_hit = weight.max(-1) > 0
    dist = np.where(any_hit, (c - arg) if spec.sign < 0 else arg, grid.empty_depth)
    res_label = np.where(any_hit, np.take_along_axis(seg_lab, arg[..., None], -1)[..., 0], 0)
    res_rgb = np.where(any_hit[..., None], np.take_along_axis(seg_rgb, arg[..., None, None], -2)[..., 0, :], 0)
    return _finish(dist, res_rgb.astype(np.uint8), res_label.astype(np.int32), grid)


# ---------------------------------------------------------------------------- fast
def triplane_fast(occ: SceneOccupancy, frame: BodyFrame, grid: SensorGridConfig = DEFAULT_GRID) -> TriPlaneMaps:
    """Fast path: visit only the occupied voxels of the voxel columns the sensor columns
    fall in (via the occupancy's column table), keeping per pixel the nearest one.

    One compiled pass in sensor-column order (:mod:`ssomotion.occupancy.kernels`) never
    touches empty sensors; each candidate is a packed ``distance << 40 | label << 24 | rgb``
    integer, so "nearer wins" is a single integer ``min``.
    """
    vx, vy, vz = _voxel_columns(occ, frame, grid)
    kfirst, kcount = _layers_of_voxel_z(vz)
    starts, ends = column_table(occ)
    nx, ny, nz = grid.shape
    empty = np.int64(grid.empty_depth) << _DIST_SHIFT
    side_x = np.full((2, ny, nz), empty, np.int64)  # neg_x, pos_x indexed [j, k]
    side_y = np.full((2, nx, nz), empty, np.int64)  # neg_y, pos_y indexed [i, k]
    vert = np.full((2, nx, ny), empty, np.int64)  # down, up indexed [i, j]
    cx, cy, cz = grid.center
    march, unpack = kernels.compiled()
    march(vx, vy, int(vz[0]), kfirst, kcount, starts, ends, _column_z(occ), _payload(occ),
          int(occ.grid_size[0]), int(occ.grid_size[1]), cx, cy, cz, grid.down_start, side_x, side_y, vert)
    # image layout: side planes (rows = z reversed, cols = y or x), top/bottom (rows = y reversed, cols = x)
    d_x, d_y, d_v = (np.empty((2, a.shape[2], a.shape[1]), np.float32) for a in (side_x, side_y, vert))
    l_x, l_y, l_v = (np.empty((2, a.shape[2], a.shape[1]), np.int32) for a in (side_x, side_y, vert))
    c_x, c_y, c_v = (np.empty((2, a.shape[2], a.shape[1], 3), np.uint8) for a in (side_x, side_y, vert))
    spacing = float(grid.spacing)
    unpack(side_x, spacing, d_x, l_x, c_x)
    unpack(side_y, spacing, d_y, l_y, c_y)
    unpack(vert, spacing, d_v, l_v, c_v)
    planes = {
        "neg_x": PlaneMap(d_x[0], c_x[0], l_x[0]), "pos_x": PlaneMap(d_x[1], c_x[1], l_x[1]),
        "neg_y": PlaneMap(d_y[0], c_y[0], l_y[0]), "pos_y": PlaneMap(d_y[1], c_y[1], l_y[1]),
        "down": PlaneMap(d_v[0], c_v[0], l_v[0]), "up": PlaneMap(d_v[1], c_v[1], l_v[1]),
    }
    return TriPlaneMaps(planes, frame, grid)


_DIST_SHIFT = 40


def _payload(occ: SceneOccupancy) -> np.ndarray:
    """``(N,) int64`` ``label << 24 | R << 16 | G << 8 | B`` per voxel (cached on the occupancy)."""
    p = occ.__dict__.get("_payload")
    if p is None:
        rgb = occ.rgb.astype(np.int64)
        p = (occ.label.astype(np.int64) << 24) | (rgb[:, 0] << 16) | (rgb[:, 1] << 8) | rgb[:, 2]
        occ.__dict__["_payload"] = p
    return p


def _layers_of_voxel_z(vz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each voxel z in ``[vz[0], vz[-1]]``: the first sensor layer that falls in it and
    how many do (``vz`` is non-decreasing; almost always one layer per voxel)."""
    span = np.arange(vz[0], vz[-1] + 1)
    first = np.searchsorted(vz, span, "left")
    count = np.searchsorted(vz, span, "right") - first
    return first.astype(np.int32), count.astype(np.int32)


def _column_z(occ: SceneOccupancy) -> np.ndarray:
    """``(N,) int32`` z index of each occupied voxel (contiguous; cached on the occupancy)."""
    z = occ.__dict__.get("_column_z")
    if z is None:
        z = occ.__dict__["_column_z"] = np.ascontiguousarray(occ.index[:, 2], dtype=np.int32)
    return z


def column_table(occ: SceneOccupancy) -> tuple[np.ndarray, np.ndarray]:
    """Per voxel column ``ix * gy + iy``: ``(gx * gy,) int64`` start / end rows of its occupied
    voxels in ``occ`` (voxels are sorted by column, then z). Cached on the occupancy."""
    cached = occ.__dict__.get("_column_table")
    if cached is not None:
        return cached
    gx, gy, gz = (int(v) for v in occ.grid_size)
    col = occ.index[:, 0].astype(np.int64) * gy + occ.index[:, 1]
    counts = np.bincount(col, minlength=gx * gy)
    ends = np.cumsum(counts)
    table = (ends - counts, ends)
    occ.__dict__["_column_table"] = table
    return table


def compute_triplanes(occ: SceneOccupancy, frame: BodyFrame, grid: SensorGridConfig = DEFAULT_GRID,
                      method: str = "fast") -> TriPlaneMaps:
    """Tri-plane maps of ``occ`` around ``frame``; ``method`` = ``fast`` or ``dense``."""
    return (triplane_fast if method == "fast" else triplane_dense)(occ, frame, grid)
