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
        depth=np.ascontiguousarray((res_depth.T[::-1] * np.float32(grid.spacing)).astype(np.float32)),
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
    """Fast path: enumerate only occupied sensors via the occupancy's per-column index,
    then take per pixel the occupied sensor closest to each start slice."""
    ii, jj, kk, rows = _occupied_sensors(occ, frame, grid)
    coords = (ii, jj, kk)
    never = np.int32(np.iinfo(np.int32).max)  # distance of sensors on the other side
    planes = {}
    cells: dict[int, np.ndarray] = {}
    for name in PLANES:
        spec = _SPECS[name]
        c = _start_index(spec, grid)
        u_ax, v_ax = [ax for ax in range(3) if ax != spec.axis]
        nu, nv = grid.shape[u_ax], grid.shape[v_ax]
        if spec.axis not in cells:
            cells[spec.axis] = coords[u_ax] * nv + coords[v_ax]
        cell = cells[spec.axis]
        signed = (c - coords[spec.axis]) if spec.sign < 0 else (coords[spec.axis] - c)
        dist = np.where(signed >= 0, signed, never)
        best = np.full(nu * nv, grid.empty_depth, np.int32)
        np.minimum.at(best, cell, dist)
        win = np.flatnonzero(dist == best[cell])
        res_label = np.zeros(nu * nv, np.int32)
        res_rgb = np.zeros((nu * nv, 3), np.uint8)
        res_label[cell[win]] = occ.label[rows[win]]
        res_rgb[cell[win]] = occ.rgb[rows[win]]
        planes[name] = _finish(best.reshape(nu, nv), res_rgb.reshape(nu, nv, 3), res_label.reshape(nu, nv), grid)
    return TriPlaneMaps(planes, frame, grid)


def _occupied_sensors(occ: SceneOccupancy, frame: BodyFrame, grid: SensorGridConfig):
    """Sensor indices ``(E,)`` i, j, k and occupancy rows ``(E,)`` of all occupied sensors.

    Per sensor column, the occupancy's column table gives the occupied voxels of the voxel
    column it falls in; each voxel is mapped back to the sensor layers whose voxel z equals
    its z (usually one layer per voxel).
    """
    empty = (np.zeros(0, np.int32),) * 4
    if len(occ) == 0:
        return empty
    vx, vy, vz = _voxel_columns(occ, frame, grid)
    gx, gy, gz = (int(v) for v in occ.grid_size)
    ok = (vx >= 0) & (vx < gx) & (vy >= 0) & (vy < gy)
    ci, cj = np.nonzero(ok)
    if len(ci) == 0:
        return empty
    starts, ends = column_table(occ)
    col = vx[ci, cj] * gy + vy[ci, cj]
    lo, hi = starts[col], ends[col]
    counts = hi - lo
    total = int(counts.sum())
    if total == 0:
        return empty
    owner = np.repeat(np.arange(len(col)), counts)
    offs = np.cumsum(counts) - counts
    rows = lo[owner] + (np.arange(total) - offs[owner])
    iz = occ.index[rows, 2].astype(np.int64)
    # sensor layers k with vz[k] == iz; vz is non-decreasing, and almost always vz[0] + k
    if np.array_equal(vz, vz[0] + np.arange(len(vz))):
        kk = iz - vz[0]
        keep = np.flatnonzero((kk >= 0) & (kk < len(vz)))
        owner, rows, kk = owner[keep], rows[keep], kk[keep]
    else:  # rounding made a layer repeat or skip a voxel: map each voxel to its run [k0, k1)
        k0 = np.searchsorted(vz, iz, "left")
        nk = np.searchsorted(vz, iz, "right") - k0
        sel = np.repeat(np.arange(total), nk)
        kk = k0[sel] + (np.arange(len(sel)) - (np.cumsum(nk) - nk)[sel])
        owner, rows = owner[sel], rows[sel]
    return ci[owner].astype(np.int32), cj[owner].astype(np.int32), kk.astype(np.int32), rows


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
