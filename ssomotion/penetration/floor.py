"""The floor a body stands on: one height per scene, from its mesh when it has one.

* **Floor-labelled faces** (:data:`ssomotion.semantics.groups.FLOOR_CLASSES`): their
  horizontal faces are binned by height (1 cm, weighted by area); among the levels holding
  at least :data:`LEVEL_SHARE` of the largest one, the highest is the floor (a floor slab's
  top, not its bottom), refined to the area-weighted median of the faces within 1 cm of it.
* **No floor label**: the lowest *walkable* level is the floor: a layer of the SSO whose
  occupied voxels have :data:`HEADROOM` metres of free space above them over at least
  :data:`MIN_FLOOR_AREA` square metres, within :data:`LOWEST_BAND` of the scene's lowest
  voxel (a mesh of furniture alone has none: its lowest parts are feet and legs). With a
  mesh, the height is refined from the horizontal faces in that layer.
* **SSO only**: the surface lies somewhere in its voxel; the SSO's floor
  (:func:`ssomotion.occupancy.analysis.floor_height`, the one the planner and the viewer
  stand the body on: the centre of the most common top layer of the floor columns, ± half a
  voxel, 2 cm at 4 cm) is taken. A mesh is the better witness, so with one its faces decide.

:func:`find_floor` returns a :class:`Floor` whose ``height`` is None when none is found,
with a one-line ``note`` saying so.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ssomotion.occupancy.analysis import floor_height
from ssomotion.occupancy.sso import SceneOccupancy
from ssomotion.scene.scene import Scene
from ssomotion.semantics.groups import FLOOR_CLASSES, label_mask

#: A level counts when it holds at least this share of the largest level's area.
LEVEL_SHARE = 0.3
#: Free space above a walkable voxel, metres.
HEADROOM = 1.0
#: Smallest walkable area that is a floor, square metres.
MIN_FLOOR_AREA = 1.0
#: A walkable level without a floor label must lie this close to the scene's bottom, metres.
LOWEST_BAND = 0.10
#: Faces whose normal is within acos(0.95) = 18 degrees of vertical are horizontal.
HORIZONTAL_NZ = 0.95
NO_FLOOR_NOTE = "no floor found; floor penetration off"


@dataclass(frozen=True)
class Floor:
    """The floor of a scene.

    Attributes:
        height: world z of the floor surface, metres, or None when no floor was found.
        source: how it was found (``"floor faces"``, ``"lowest walkable faces"``,
            ``"floor voxels"``, ``"lowest walkable voxels"``, ``"none"``).
        note: a one-line remark for the user ("no floor found; floor penetration off").
    """

    height: float | None
    source: str
    note: str = ""


def _horizontal_faces(scene: Scene, keep: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(z (F',), area (F',))`` of the horizontal faces of ``scene`` (optionally only those
    with ``keep (F,)``)."""
    tri = np.asarray(scene.vertices, np.float64)[np.asarray(scene.faces)]  # (F, 3, 3)
    if keep is not None:
        tri = tri[keep]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    double_area = np.linalg.norm(n, axis=1)
    ok = double_area > 1e-12
    nz = np.abs(n[:, 2]) / np.where(ok, double_area, 1.0)
    flat = ok & (nz >= HORIZONTAL_NZ)
    return tri[flat, :, 2].mean(1), 0.5 * double_area[flat]


def dominant_level(z: np.ndarray, area: np.ndarray, bin_size: float = 0.01, window: int = 2) -> float | None:
    """The highest level (bins of ``bin_size`` metres) holding :data:`LEVEL_SHARE` of the
    largest level's area, refined to the area-weighted median of the heights within
    ``window`` bins of it (metres); None when empty."""
    if len(z) == 0 or float(area.sum()) <= 0:
        return None
    b = np.floor(z / bin_size).astype(np.int64)
    bins, inv = np.unique(b, return_inverse=True)
    weight = np.bincount(inv, weights=area)
    top = bins[weight >= LEVEL_SHARE * weight.max()].max()
    near = np.abs(b - top) <= window
    zz, ww = z[near], area[near]
    order = np.argsort(zz)
    cum = np.cumsum(ww[order])
    return float(zz[order][np.searchsorted(cum, 0.5 * cum[-1])])


def _walkable_layer(occ: SceneOccupancy) -> int | None:
    """The z index of the lowest walkable voxel layer of ``occ`` near its bottom (module doc)."""
    if not len(occ):
        return None
    gx, gy, gz = (int(v) for v in occ.grid_size)
    i, j, k = occ.index.T.astype(np.int64)
    col = i * gy + j
    order = np.lexsort((k, col))
    col, k = col[order], k[order]
    nxt = np.empty_like(k)  # the next occupied voxel above in the same column (gz + headroom: none)
    same = col[1:] == col[:-1]
    nxt[:-1] = np.where(same, k[1:], gz + 10_000)
    nxt[-1] = gz + 10_000
    head = int(np.ceil(HEADROOM / occ.voxel_size))
    walkable = (nxt - k - 1) >= head
    need = MIN_FLOOR_AREA / occ.voxel_size**2
    counts = np.bincount(k[walkable], minlength=gz)
    lowest = int(k.min())
    band = int(np.ceil(LOWEST_BAND / occ.voxel_size))
    for layer in range(lowest, min(lowest + band + 1, gz)):
        if counts[layer] >= need:
            return layer
    return None


def find_floor(occ: SceneOccupancy, scene: Scene | None = None) -> Floor:
    """The floor of a scene given by its SSO and, when there is one, its mesh (module doc)."""
    is_floor = label_mask(FLOOR_CLASSES)
    if scene is not None:
        keep = is_floor[scene.face_label_array()]
        if keep.any():
            h = dominant_level(*_horizontal_faces(scene, keep))
            if h is not None:
                return Floor(h, "floor faces")
    floor_voxels = is_floor[occ.label] if len(occ) else np.zeros(0, bool)
    if scene is None and floor_voxels.any():
        # the SSO's one floor (the planner stands the body on it): the most common top
        # layer of the floor columns, at its centre
        return Floor(floor_height(occ), "floor voxels")
    layer = _walkable_layer(occ)
    if layer is None:
        return Floor(None, "none", NO_FLOOR_NOTE)
    lo = occ.min_bound[2] + layer * occ.voxel_size
    if scene is not None:
        z, area = _horizontal_faces(scene)
        inside = (z >= lo) & (z < lo + occ.voxel_size)
        h = dominant_level(z[inside], area[inside])
        if h is not None:
            return Floor(h, "lowest walkable faces")
    return Floor(float(lo + 0.5 * occ.voxel_size), "lowest walkable voxels")


__all__ = ["Floor", "find_floor", "dominant_level", "NO_FLOOR_NOTE"]
