"""What a scene's semantic occupancy says about the scene: its floor height and the
connected objects of a label (*ours*).

One home for these readings of the SSO, used by navigation (the walkable map stands on
:func:`floor_height`), object finding (:func:`~ssomotion.synthesis.objects.objects_from_occupancy`)
and the evaluation's seat and bed surfaces (:func:`~ssomotion.evaluation.scenes.occupancy_surfaces`).
Voxel centres are :meth:`~ssomotion.occupancy.sso.SceneOccupancy.centers` /
:meth:`~ssomotion.occupancy.sso.SceneOccupancy.layer_z`.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from scipy import ndimage

from ssomotion.errors import SSOMotionError
from ssomotion.occupancy.sso import SceneOccupancy
from ssomotion.semantics.groups import FLOOR_CLASSES
from ssomotion.semantics.vocab import GLOBAL


def floor_height(occ: SceneOccupancy, labels: Sequence[str] = FLOOR_CLASSES) -> float:
    """World z of the floor, metres: the centre of the most common top layer of the columns
    of the voxels labelled ``labels``, else of the most common lowest occupied layer of all
    columns."""
    if len(occ) == 0:
        raise SSOMotionError(f"occupancy {occ.name!r} is empty; no floor to walk on")
    ids = [GLOBAL.index[n] for n in labels if n in GLOBAL.index]
    floor = np.isin(occ.label, ids)
    idx = occ.index[floor] if floor.any() else occ.index
    gx, gy = int(occ.grid_size[0]), int(occ.grid_size[1])
    col = idx[:, 0].astype(np.int64) * gy + idx[:, 1]
    pick = np.full(gx * gy, -1 if floor.any() else np.iinfo(np.int64).max, np.int64)
    (np.maximum if floor.any() else np.minimum).at(pick, col, idx[:, 2].astype(np.int64))
    layers = pick[np.unique(col)]
    k = int(np.bincount(layers).argmax())
    return float(occ.layer_z(k))


def label_components(occ: SceneOccupancy, label: int, connectivity: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The connected components of the voxels of ``label`` (an id of
    :data:`~ssomotion.semantics.vocab.GLOBAL`): ``(index (N, 3) int64`` those voxels' grid
    indices, ``ids (N,)`` each one's component 1..n, ``sizes (n + 1,)`` voxels per component,
    ``sizes[0] = 0)``. ``connectivity`` 1 / 2 / 3: faces / edges / corners (26 neighbours).
    Components are numbered in raster (x, y, z) order of their first voxel, as
    ``scipy.ndimage.label`` numbers them on the whole grid; the grid is cropped to the
    label's voxels first."""
    idx = occ.index[occ.label == label].astype(np.int64)
    if not len(idx):
        return idx.reshape(0, 3), np.zeros(0, np.int64), np.zeros(1, np.int64)
    lo = idx.min(0)
    grid = np.zeros(idx.max(0) - lo + 1, bool)
    grid[tuple((idx - lo).T)] = True
    comp, n = ndimage.label(grid, structure=ndimage.generate_binary_structure(3, connectivity))
    ids = comp[tuple((idx - lo).T)].astype(np.int64)
    return idx, ids, np.bincount(ids, minlength=n + 1)


__all__ = ["floor_height", "label_components"]
