"""Scene semantic occupancy (SSO): a sparse set of labelled, coloured voxels.

A scene is voxelised at 4 cm: a voxel's colour is the mean RGB of the surface samples in
it, its label the majority label; voxels whose label is void (0) are dropped. Indices
follow the official convention: ``index = floor((p - min_bound) / voxel_size)``.

Storage is compact (N occupied voxels) with a hashed lookup: the voxels are kept sorted by
their linear key ``(ix * gy + iy) * gz + iz`` so a lookup is one ``searchsorted``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from ssomotion.errors import InputFileError, ValueRangeError
from ssomotion.io import save_npz
from ssomotion.semantics.vocab import GLOBAL, Vocabulary

#: keys of our own ``.npz`` SSO files
NPZ_KEYS = ("index", "rgb", "label", "voxel_size", "min_bound", "grid_size", "label_names")


@dataclass(frozen=True, eq=False)
class SceneOccupancy:
    """Occupied voxels of a scene, labels in the global vocabulary.

    Attributes:
        index: ``(N, 3) int32`` voxel indices (ix, iy, iz), sorted by linear key, unique.
        rgb: ``(N, 3) uint8`` mean colour.
        label: ``(N,) int32`` global label ids, all > 0.
        voxel_size: voxel edge, metres.
        min_bound: ``(3,) float64`` world position of the corner of voxel (0, 0, 0), metres.
        grid_size: ``(3,) int64`` number of voxels along x, y, z.
        name: scene name.
        source_vocabulary: the vocabulary of the file it was read from (official
            ``compact_occ.npy`` files store dataset ids; they are written back in it).
    """

    index: np.ndarray
    rgb: np.ndarray
    label: np.ndarray
    voxel_size: float
    min_bound: np.ndarray
    grid_size: np.ndarray
    name: str = ""
    source_vocabulary: Vocabulary = GLOBAL
    row_order: np.ndarray | None = field(default=None, repr=False)
    """``(N,)`` the input row of each (sorted) voxel, so that an official file read in is
    written back in its own row order."""
    official_info: dict | None = field(default=None, repr=False)
    """The info JSON values of an official file this occupancy was read from."""

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_voxels(
        cls,
        index: np.ndarray,
        rgb: np.ndarray,
        label: np.ndarray,
        voxel_size: float,
        min_bound: np.ndarray,
        grid_size: np.ndarray,
        name: str = "",
        source_vocabulary: Vocabulary = GLOBAL,
        what: str = "occupancy",
    ) -> "SceneOccupancy":
        """Validate and sort voxels; ``what`` names the source in error messages."""
        index = np.asarray(index)
        rgb = np.asarray(rgb)
        label = np.asarray(label)
        grid_size = np.asarray(grid_size, dtype=np.int64).reshape(-1)
        min_bound = np.asarray(min_bound, dtype=np.float64).reshape(-1)
        n = len(index)
        if index.ndim != 2 or index.shape[1] != 3 or rgb.shape != (n, 3) or label.shape != (n,):
            raise ValueRangeError(f"{what}: expected index (N, 3), rgb (N, 3), label (N,), got {index.shape}, {rgb.shape}, {label.shape}")
        if grid_size.shape != (3,) or min_bound.shape != (3,) or (grid_size <= 0).any():
            raise ValueRangeError(f"{what}: grid_size and min_bound must be 3 positive values / 3 values")
        if not (np.isfinite(min_bound).all() and np.isfinite(voxel_size) and voxel_size > 0):
            raise ValueRangeError(f"{what}: voxel_size must be > 0 and min_bound finite")
        if n and ((index < 0).any() or (index >= grid_size).any()):
            raise ValueRangeError(f"{what}: voxel indices outside the grid {grid_size.tolist()}")
        if n and ((rgb < 0).any() or (rgb > 255).any()):
            raise ValueRangeError(f"{what}: colours must lie in [0, 255]")
        GLOBAL.check_ids(label, what)
        if n and (label <= 0).any():
            raise ValueRangeError(f"{what}: occupied voxels must have a non-void label (> 0)")
        keys = _linear(index.astype(np.int64), grid_size)
        order = np.argsort(keys, kind="stable")
        if n > 1 and (np.diff(keys[order]) == 0).any():
            raise ValueRangeError(f"{what}: duplicate voxel indices")
        return cls(
            index=index[order].astype(np.int32),
            rgb=rgb[order].astype(np.uint8),
            label=label[order].astype(np.int32),
            voxel_size=float(voxel_size),
            min_bound=min_bound,
            grid_size=grid_size,
            name=name,
            source_vocabulary=source_vocabulary,
            row_order=order,
        )

    # ------------------------------------------------------------------ lookups
    def __len__(self) -> int:
        return len(self.index)

    @cached_property
    def keys(self) -> np.ndarray:
        """``(N,) int64`` sorted linear keys of the occupied voxels."""
        return _linear(self.index.astype(np.int64), self.grid_size)

    @property
    def max_bound(self) -> np.ndarray:
        return self.min_bound + self.grid_size * self.voxel_size

    def voxel_of(self, points: np.ndarray) -> np.ndarray:
        """``(..., 3) int64`` voxel indices of world points ``(..., 3)`` (may lie outside the grid)."""
        return np.floor((np.asarray(points, dtype=np.float64) - self.min_bound) / self.voxel_size).astype(np.int64)

    def lookup(self, ijk: np.ndarray) -> np.ndarray:
        """Row of each voxel index ``(..., 3)`` in this occupancy, or -1 when empty/outside."""
        ijk = np.asarray(ijk, dtype=np.int64)
        inside = ((ijk >= 0) & (ijk < self.grid_size)).all(-1)
        keys = _linear(np.where(inside[..., None], ijk, 0), self.grid_size)
        pos = np.searchsorted(self.keys, keys)
        pos = np.minimum(pos, max(len(self.keys) - 1, 0))
        hit = inside & (len(self.keys) > 0)
        if len(self.keys):
            hit &= self.keys[pos] == keys
        return np.where(hit, pos, -1)

    def centers(self) -> np.ndarray:
        """``(N, 3) float64`` world centres of the occupied voxels, metres."""
        return self.min_bound + (self.index + 0.5) * self.voxel_size

    def layer_z(self, k):
        """World z (metres) of the centres of voxel layers ``k`` (an index or an array)."""
        return self.min_bound[2] + (np.asarray(k) + 0.5) * self.voxel_size

    def cell_xy(self, cells: np.ndarray) -> np.ndarray:
        """``(..., 2)`` world x, y (metres) of the centres of voxel columns ``cells (..., 2)``."""
        return self.min_bound[:2] + (np.asarray(cells) + 0.5) * self.voxel_size

    def dense(self) -> tuple[np.ndarray, np.ndarray]:
        """Dense ``(gx, gy, gz) int32`` label grid and ``(gx, gy, gz, 3) uint8`` colour grid."""
        gx, gy, gz = (int(v) for v in self.grid_size)
        lab = np.zeros((gx, gy, gz), np.int32)
        rgb = np.zeros((gx, gy, gz, 3), np.uint8)
        i, j, k = self.index.T
        lab[i, j, k] = self.label
        rgb[i, j, k] = self.rgb
        return lab, rgb

    def occupied_mask(self) -> np.ndarray:
        """Dense ``(gx, gy, gz) bool`` occupancy."""
        return self.dense()[0] > 0

    # ------------------------------------------------------------------ I/O
    def save(self, path: str | Path) -> Path:
        """Write our ``.npz`` form (atomic)."""
        return save_npz(
            path,
            index=self.index,
            rgb=self.rgb,
            label=self.label,
            voxel_size=np.float64(self.voxel_size),
            min_bound=self.min_bound,
            grid_size=self.grid_size,
            label_names=np.array(GLOBAL.names),
            name=np.array(self.name),
        )


def _linear(ijk: np.ndarray, grid_size: np.ndarray) -> np.ndarray:
    gy, gz = int(grid_size[1]), int(grid_size[2])
    return (ijk[..., 0] * gy + ijk[..., 1]) * gz + ijk[..., 2]


def load_npz(path: str | Path) -> SceneOccupancy:
    """Read our ``.npz`` SSO file."""
    path = Path(path)
    if not path.is_file():
        raise InputFileError(path, "no such SSO file")
    try:
        with np.load(path, allow_pickle=False) as z:
            missing = [k for k in NPZ_KEYS if k not in z.files]
            if missing:
                raise InputFileError(path, f"not an ssomotion SSO file: missing keys {missing}")
            names = tuple(str(s) for s in z["label_names"])
            if names != GLOBAL.names:
                raise InputFileError(path, "SSO labels use a different global vocabulary than this ssomotion version")
            arrays = {k: z[k] for k in NPZ_KEYS}
            name = str(z["name"]) if "name" in z.files else path.stem
    except InputFileError:
        raise
    except Exception as e:  # zipfile / pickle / format errors
        raise InputFileError(path, f"unreadable SSO .npz ({type(e).__name__}: {e})") from None
    try:
        return SceneOccupancy.from_voxels(
            arrays["index"], arrays["rgb"], arrays["label"], float(arrays["voxel_size"]),
            arrays["min_bound"], arrays["grid_size"], name=name, what=str(path),
        )
    except ValueRangeError as e:
        raise InputFileError(path, str(e).removeprefix(f"{path}: ")) from None
