"""The official SSOMotion occupancy files: ``compact_occ.npy`` + ``compact_occ_info.json``.

``compact_occ.npy`` holds int32 rows ``[ix, iy, iz, R, G, B, 255, label]`` with labels of
the dataset's own vocabulary; ``compact_occ_info.json`` holds
``{"voxel_size", "grid_size", "min_bound", "max_bound"}``. Reading converts labels to the
global vocabulary by name; writing converts back, so read -> write reproduces a file
exactly (same rows in the same order, same info values).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from ssomotion.errors import InputFileError, ValueRangeError
from ssomotion.io import save_json, save_npy
from ssomotion.occupancy.sso import SceneOccupancy
from ssomotion.semantics.vocab import GLOBAL, Vocabulary, to_global

INFO_NAME = "compact_occ_info.json"
_INFO_KEYS = ("voxel_size", "grid_size", "min_bound", "max_bound")


def info_path_for(npy_path: Path) -> Path:
    """The info JSON beside ``npy_path`` (``compact_occ_info.json`` or ``{stem}_info.json``)."""
    for cand in (npy_path.with_name(f"{npy_path.stem}_info.json"), npy_path.with_name(INFO_NAME)):
        if cand.is_file():
            return cand
    return npy_path.with_name(INFO_NAME)


def read_compact_occ(path: str | Path, vocabulary: Vocabulary) -> SceneOccupancy:
    """Read an official ``compact_occ.npy`` whose labels are ids of ``vocabulary``."""
    path = Path(path)
    if not path.is_file():
        raise InputFileError(path, "no such compact_occ.npy file")
    info_file = info_path_for(path)
    if not info_file.is_file():
        raise InputFileError(info_file, f"missing: the info JSON expected beside {path.name}")
    try:
        info = json.loads(info_file.read_text())
    except (OSError, ValueError) as e:
        raise InputFileError(info_file, f"not valid JSON ({e})") from None
    missing = [k for k in _INFO_KEYS if k not in info]
    if missing:
        raise InputFileError(info_file, f"missing keys {missing}; expected {list(_INFO_KEYS)}")
    try:
        rows = np.load(path, allow_pickle=False)
    except Exception as e:
        raise InputFileError(path, f"unreadable .npy ({type(e).__name__}: {e})") from None
    if rows.ndim != 2 or rows.shape[1] != 8 or not np.issubdtype(rows.dtype, np.integer):
        raise InputFileError(path, f"expected int32 rows [ix, iy, iz, R, G, B, 255, label] of shape (N, 8), got {rows.dtype} {rows.shape}")
    voxel, grid, lo, hi = (info[k] for k in _INFO_KEYS)
    grid_a, lo_a, hi_a = np.asarray(grid, np.int64), np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    if grid_a.shape != (3,) or lo_a.shape != (3,) or hi_a.shape != (3,) or not float(voxel) > 0:
        raise InputFileError(info_file, "grid_size, min_bound, max_bound must be 3 numbers each and voxel_size > 0")
    if not np.allclose(lo_a + grid_a * float(voxel), hi_a, atol=1e-6 + 1e-3 * float(voxel)):
        raise InputFileError(info_file, "max_bound != min_bound + grid_size * voxel_size")
    if len(rows) and ((rows[:, :3] < 0).any() or (rows[:, :3] >= grid_a).any()):
        raise InputFileError(path, f"voxel indices outside grid_size {grid_a.tolist()} of {info_file.name} (mismatched info?)")
    local = rows[:, 7]
    if len(rows) and (local.min() < 0 or local.max() >= len(vocabulary)):
        raise InputFileError(path, f"labels must be {vocabulary.name} ids in [0, {len(vocabulary) - 1}], got [{local.min()}, {local.max()}]")
    keep = local > 0  # void voxels never occupy space
    if not keep.all():
        raise InputFileError(path, f"{int((~keep).sum())} voxels have the void label 0; official files never store void voxels")
    labels = to_global(vocabulary)[local]
    try:
        occ = SceneOccupancy.from_voxels(
            rows[:, :3], rows[:, 3:6], labels, float(voxel), lo_a, grid_a,
            name=path.parent.name or path.stem, source_vocabulary=vocabulary, what=str(path),
        )
    except ValueRangeError as e:
        raise InputFileError(path, str(e).removeprefix(f"{path}: ")) from None
    return dataclasses.replace(occ, official_info={k: info[k] for k in _INFO_KEYS})


def write_compact_occ(occ: SceneOccupancy, path: str | Path, vocabulary: Vocabulary | None = None) -> tuple[Path, Path]:
    """Write ``occ`` as an official ``compact_occ.npy`` + ``compact_occ_info.json`` (atomic).

    Labels are written in ``vocabulary`` (default: the one the occupancy was read in);
    classes that vocabulary lacks are an error. Occupancies read from an official file are
    written in their original row order with their original info values.
    """
    path = Path(path)
    vocab = vocabulary or occ.source_vocabulary
    lut = np.full(len(GLOBAL), -1, np.int64)
    lut[to_global(vocab)[::-1]] = np.arange(len(vocab))[::-1]  # first local id per global id
    local = lut[occ.label]
    if (local < 0).any():
        bad = sorted({GLOBAL.names[i] for i in occ.label[local < 0]})
        raise ValueRangeError(f"cannot write labels {bad} in the {vocab.name} vocabulary; write them in the global vocabulary (--vocab global)")
    rows = np.empty((len(occ), 8), np.int32)
    rows[:, :3] = occ.index
    rows[:, 3:6] = occ.rgb
    rows[:, 6] = 255
    rows[:, 7] = local
    if occ.row_order is not None:
        inv = np.empty_like(occ.row_order)
        inv[occ.row_order] = np.arange(len(occ.row_order))
        rows = rows[inv]
    info = occ.official_info or {
        "voxel_size": occ.voxel_size,
        "grid_size": [int(v) for v in occ.grid_size],
        "min_bound": [float(v) for v in occ.min_bound],
        "max_bound": [float(v) for v in occ.max_bound],
    }
    info_file = path.with_name(INFO_NAME if path.name == "compact_occ.npy" else f"{path.stem}_info.json")
    save_npy(path, rows)
    save_json(info_file, info, indent=4)
    return path, info_file
