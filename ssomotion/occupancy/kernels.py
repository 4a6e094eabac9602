"""The compiled loops of the tri-plane fast path (:func:`ssomotion.occupancy.triplane.triplane_fast`).

They are written once, here, in plain Python over numpy arrays, and compiled by numba in one
of two ways (:func:`compiled` picks):

* **ahead of time** (the default after ``make setup``): :mod:`ssomotion.occupancy.build_kernels`
  compiles them with ``numba.pycc`` into the C extension ``ssomotion.occupancy._kernels_aot``
  next to this file, with a digest of this file beside it (``_kernels_aot.digest``). Loading
  it costs about a millisecond and imports no numba. A JIT-compiled kernel instead costs a
  fresh process 0.6-0.8 s before its first tri-plane (numba's import, then loading its
  cached machine code through LLVM), which every ``ssomotion synthesize`` paid;
* **just in time** (``numba.njit(cache=True)``, on first use), when the extension is missing
  (an install from a wheel, which carries no machine code), was built from another version
  of this file (its digest differs), or ``SSOMOTION_JIT_KERNELS=1`` asks for it.

Both compile the same functions, so they give the same output (a test runs both).
"""

from __future__ import annotations

import hashlib
import logging
import os
from pathlib import Path
from typing import Callable

import numpy as np

log = logging.getLogger(__name__)

#: numba signatures of the two kernels (the ahead-of-time build needs them): the dtypes
#: :func:`~ssomotion.occupancy.triplane.triplane_fast` passes, every array C-contiguous.
SIGNATURES = {
    "march_sparse": "void(i8[:,::1], i8[:,::1], i8, i4[::1], i4[::1], i8[::1], i8[::1], i4[::1], i8[::1], i8, i8, i8, i8, "
                    "i8, i8, i8[:,:,::1], i8[:,:,::1], i8[:,:,::1])",
    "unpack_images": "void(i8[:,:,::1], f8, f4[:,:,::1], i4[:,:,::1], u1[:,:,:,::1])",
}
#: The compiled extension's module name, and the environment switch to the JIT kernels.
AOT_MODULE = "_kernels_aot"
ENV_JIT = "SSOMOTION_JIT_KERNELS"


def march_sparse(vx, vy, vz0, kfirst, kcount, starts, ends, occ_z, payload, gx, gy,
                 cx, cy, cz, down_start, side_x, side_y, vert):  # pragma: no cover - compiled
    """Fill the packed planes ``side_x[0/1, j, k]`` (-x / +x), ``side_y[0/1, i, k]`` (-y /
    +y) and ``vert[0/1, i, j]`` (down / up) with the smallest candidate ``distance << 40 |
    payload`` of each pixel.

    ``vx, vy (X, Y)``: the voxel column of each sensor column; ``vz0``: the voxel layer of
    the lowest sensor layer; ``kfirst, kcount``: per voxel layer from ``vz0``, its first
    sensor layer and how many fall in it; ``starts, ends``: per voxel column ``ix * gy +
    iy``, its occupied voxels' rows; ``occ_z, payload``: per occupied voxel, its layer and
    ``label << 24 | rgb``; ``cx, cy, cz``: the sensor grid's centre; ``down_start``: the
    layer the down map looks from.
    """
    nx, ny = vx.shape
    span = kfirst.shape[0]
    shift = 40
    for i in range(nx):
        for j in range(ny):
            ix, iy = vx[i, j], vy[i, j]
            if ix < 0 or ix >= gx or iy < 0 or iy >= gy:
                continue
            col = ix * gy + iy
            for r in range(starts[col], ends[col]):
                s = occ_z[r] - vz0
                if s < 0 or s >= span:
                    continue
                p = payload[r]
                for k in range(kfirst[s], kfirst[s] + kcount[s]):
                    if i <= cx:
                        side_x[0, j, k] = min(side_x[0, j, k], ((cx - i) << shift) | p)
                    if i >= cx:
                        side_x[1, j, k] = min(side_x[1, j, k], ((i - cx) << shift) | p)
                    if j <= cy:
                        side_y[0, i, k] = min(side_y[0, i, k], ((cy - j) << shift) | p)
                    if j >= cy:
                        side_y[1, i, k] = min(side_y[1, i, k], ((j - cy) << shift) | p)
                    if k <= down_start:
                        vert[0, i, j] = min(vert[0, i, j], ((down_start - k) << shift) | p)
                    if k >= cz:
                        vert[1, i, j] = min(vert[1, i, j], ((k - cz) << shift) | p)


def unpack_images(packed, spacing, depth, label, rgb):  # pragma: no cover - compiled
    """Packed ``(2, U, V)`` -> two images ``(2, V, U)`` (rows = v reversed, cols = u) of
    depth (metres: distance steps times ``spacing``), label and RGB; empty rays hold only
    a distance, so their label and colour unpack to 0."""
    n, nu, nv = packed.shape
    for p in range(n):
        for u in range(nu):
            for v in range(nv):
                x = packed[p, u, v]
                row = nv - 1 - v
                depth[p, row, u] = np.float32((x >> 40) * spacing)
                label[p, row, u] = (x >> 24) & 0xFFFF
                rgb[p, row, u, 0] = (x >> 16) & 0xFF
                rgb[p, row, u, 1] = (x >> 8) & 0xFF
                rgb[p, row, u, 2] = x & 0xFF


Kernels = tuple[Callable[..., None], Callable[..., None]]
_loaded: dict[str, object] = {}


def source_digest() -> str:
    """SHA-256 (16 hex digits) of this file: what the ahead-of-time build was made from."""
    return hashlib.sha256(Path(__file__).read_bytes()).hexdigest()[:16]


def aot_paths() -> tuple[Path, Path]:
    """Where the ahead-of-time build goes: ``(folder, digest file)`` (this package's folder)."""
    here = Path(__file__).resolve().parent
    return here, here / f"{AOT_MODULE}.digest"


def _ahead_of_time() -> Kernels | None:
    """The ahead-of-time kernels, or None (with the reason logged) when they cannot be used."""
    _, digest_file = aot_paths()
    try:
        from ssomotion.occupancy import _kernels_aot as aot  # type: ignore[attr-defined]
    except ImportError:
        log.debug("tri-plane kernels: no ahead-of-time build (make setup builds it); compiling just in time")
        return None
    built = digest_file.read_text().strip() if digest_file.is_file() else ""
    if built != source_digest():
        log.warning("tri-plane kernels: the ahead-of-time build is of another kernels.py (%s, now %s); compiling "
                    "just in time (make setup rebuilds it)", built or "no digest", source_digest())
        return None
    return aot.march_sparse, aot.unpack_images


def _just_in_time() -> Kernels:
    import numba

    jit = numba.njit(cache=True, nogil=True)
    return jit(march_sparse), jit(unpack_images)


def compiled(how: str | None = None) -> Kernels:
    """``(march_sparse, unpack_images)`` compiled: ``how`` = ``"aot"`` (the ahead-of-time
    build; raises :class:`ImportError` when it cannot be used), ``"jit"`` (numba, on first
    call), or None: the ahead-of-time build when it can be used (and ``SSOMOTION_JIT_KERNELS``
    is not ``1``), else the JIT ones. Loaded once per process and kind."""
    if how is None:
        how = "jit" if os.environ.get(ENV_JIT) == "1" else "auto"
    if how not in _loaded:
        if how == "jit":
            _loaded[how] = _just_in_time()
        elif how == "aot":
            got = _ahead_of_time()
            if got is None:
                raise ImportError("the ahead-of-time tri-plane kernels are not built for this kernels.py "
                                  "(python -m ssomotion.occupancy.build_kernels)")
            _loaded[how] = got
        elif how == "auto":
            _loaded[how] = _ahead_of_time() or compiled("jit")
        else:
            raise ValueError(f"kernels are compiled 'aot' or 'jit', not {how!r}")
    return _loaded[how]  # type: ignore[return-value]


__all__ = ["march_sparse", "unpack_images", "compiled", "source_digest", "aot_paths", "SIGNATURES", "AOT_MODULE", "ENV_JIT"]
