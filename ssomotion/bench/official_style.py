"""The official pipeline's way of computing tri-plane maps, re-written from its description
(facts file), for side-by-side timing: a dense scene tensor sampled at every sensor with
``torch.nn.functional.grid_sample(mode="nearest", align_corners=True)``, then each plane
by the weighted arg-max over the marched axis. Only used by ``ssomotion bench triplane``.
"""

from __future__ import annotations

import numpy as np
import torch

from ssomotion.occupancy import BodyFrame, SceneOccupancy, sensor_points
from ssomotion.occupancy.config import DEFAULT_GRID, SensorGridConfig


def dense_scene_tensor(occ: SceneOccupancy) -> torch.Tensor:
    """``(1, 4, Z, Y, X) float32``: R, G, B, label per voxel (the official layout)."""
    lab, rgb = occ.dense()
    vol = np.concatenate([rgb.astype(np.float32), lab[..., None].astype(np.float32)], -1)  # (X, Y, Z, 4)
    return torch.from_numpy(np.ascontiguousarray(vol.transpose(3, 2, 1, 0)))[None]


def triplane_official_style(scene: torch.Tensor, occ: SceneOccupancy, frame: BodyFrame,
                            grid: SensorGridConfig = DEFAULT_GRID) -> dict[str, torch.Tensor]:
    """Five planes ``{name: (5, H, W)}`` (depth in steps, R, G, B, label) as the official code."""
    pts = torch.from_numpy(sensor_points(frame, grid)).float()  # (X, Y, Z, 3)
    size = torch.as_tensor(occ.grid_size, dtype=torch.float32)
    lo = torch.as_tensor(occ.min_bound, dtype=torch.float32)
    hi = lo + size * occ.voxel_size
    norm = (pts - (lo + hi) / 2) * (2 * size / (size - 1) / (hi - lo))
    local = torch.nn.functional.grid_sample(scene, norm[None], mode="nearest", padding_mode="zeros", align_corners=True)[0]
    # local: (4, X, Y, Z)
    cx, cy, cz = grid.center
    out = {}
    out["neg_x"], out["pos_x"] = _decompose(local, cx)
    out["neg_y"], out["pos_y"] = _decompose(local.permute(0, 2, 1, 3), cy)
    out["down"], _ = _decompose(local.permute(0, 3, 1, 2), grid.down_start)
    return out


def _decompose(local: torch.Tensor, c: int) -> tuple[torch.Tensor, torch.Tensor]:
    """March axis 1 of ``local (4, A, U, V)`` both ways from index ``c``."""
    vol = local.permute(0, 3, 2, 1)  # (4, V, U, A)
    occupied = vol[3:4].clamp(0, 1)
    n = vol.shape[-1]
    planes = []
    for seg, closeness in ((slice(0, c + 1), torch.arange(1, c + 2)), (slice(c, n), torch.arange(n - c, 0, -1))):
        weight = occupied[..., seg] * closeness
        idx = weight.max(-1)[1]
        depth = (len(closeness) - weight.max(-1)[0])
        vals = vol[..., seg].gather(-1, idx.expand(4, -1, -1)[..., None])[..., 0]
        plane = torch.cat([depth[None] if depth.dim() == 2 else depth, vals], 0).permute(0, 2, 1)
        planes.append(torch.rot90(plane, 1, (1, 2)))
    return planes[0], planes[1]
