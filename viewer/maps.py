"""Tri-plane map images for the panels: RGB, colour-mapped depth, semantic palette.

Everything is numpy; the Qt panels only wrap the arrays in ``QImage``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ssomotion.occupancy.sheet import PLANE_TITLES
from ssomotion.occupancy.triplane import MODEL_PLANES, PLANES, PlaneMap, TriPlaneMaps
from ssomotion.semantics.palette import colorize_labels
from ssomotion.semantics.vocab import GLOBAL

MAP_MODES = ("rgb", "depth", "semantic")
MODE_TITLES = {"rgb": "RGB", "depth": "depth", "semantic": "semantic"}
#: Colour map of depth images (as in the contact sheet: near = bright).
DEPTH_CMAP = "viridis_r"

__all__ = ["MAP_MODES", "PLANES", "MODEL_PLANES", "PLANE_TITLES", "plane_image", "pixel_info", "PixelInfo", "is_model_plane"]


def is_model_plane(plane: str) -> bool:
    """Whether the model sees ``plane`` (``up``, the ceiling view, it does not)."""
    return plane in MODEL_PLANES


@lru_cache(maxsize=2)
def depth_lut(name: str = DEPTH_CMAP) -> np.ndarray:
    """``(256, 3) uint8`` colour table of the depth colour map."""
    from matplotlib import colormaps

    return (colormaps[name](np.linspace(0, 1, 256))[:, :3] * 255).round().astype(np.uint8)


def depth_image(depth: np.ndarray, max_depth: float) -> np.ndarray:
    """Depth ``(H, W)`` metres -> ``(H, W, 3) uint8``; empty rays (``>= max_depth``) dark grey."""
    idx = np.clip(np.asarray(depth) / max_depth * 255, 0, 255).astype(np.uint8)
    out = depth_lut()[idx]
    out[np.asarray(depth) >= max_depth - 1e-6] = (40, 40, 40)
    return out


def plane_image(m: PlaneMap, mode: str, max_depth: float) -> np.ndarray:
    """The ``(H, W, 3) uint8`` image of one plane in ``mode`` (one of :data:`MAP_MODES`)."""
    if mode == "rgb":
        return np.ascontiguousarray(m.rgb)
    if mode == "depth":
        return depth_image(m.depth, max_depth)
    if mode == "semantic":
        return np.ascontiguousarray(colorize_labels(m.label))
    raise ValueError(f"map mode must be one of {MAP_MODES}, got {mode!r}")


def max_depth(maps: TriPlaneMaps) -> float:
    """Depth of an empty ray, metres (2.04 m for the paper's grid)."""
    return maps.grid.empty_depth * maps.grid.spacing


@dataclass(frozen=True)
class PixelInfo:
    plane: str
    row: int
    col: int
    label: int
    depth: float
    rgb: tuple[int, int, int]
    empty: bool

    @property
    def label_name(self) -> str:
        return GLOBAL.names[self.label]

    def describe(self) -> str:
        where = f"{PLANE_TITLES[self.plane]} [{self.row}, {self.col}]"
        if self.empty:
            return f"{where}: nothing within {self.depth:.2f} m"
        return f"{where}: {self.label_name} (label {self.label}), depth {self.depth:.2f} m"


def pixel_info(maps: TriPlaneMaps, plane: str, row: int, col: int) -> PixelInfo | None:
    """What one map pixel shows, or None outside the image."""
    m = maps[plane]
    h, w = m.label.shape
    if not (0 <= row < h and 0 <= col < w):
        return None
    d = float(m.depth[row, col])
    lab = int(m.label[row, col])
    return PixelInfo(plane, row, col, lab, d, tuple(int(c) for c in m.rgb[row, col]), lab == 0 and d >= max_depth(maps) - 1e-6)
