"""A fixed colour per global label id, for semantic images and legends."""

from __future__ import annotations

import colorsys
from functools import lru_cache

import numpy as np

from ssomotion.semantics.vocab import GLOBAL, VOID


@lru_cache(maxsize=4)
def label_palette(n: int = len(GLOBAL)) -> np.ndarray:
    """``(n, 3) uint8`` colours: void black, ``unknown`` grey, others spread by the golden
    ratio in hue with alternating lightness so neighbouring ids differ."""
    out = np.zeros((n, 3), np.uint8)
    for i in range(1, n):
        h = (i * 0.618033988749895) % 1.0
        l = 0.45 + 0.15 * (i % 3) / 2
        out[i] = np.round(np.array(colorsys.hls_to_rgb(h, l, 0.65)) * 255)
    if n == len(GLOBAL):
        out[GLOBAL.unknown_id] = (150, 150, 150)
        out[GLOBAL.index[VOID]] = 0
    return out


def colorize_labels(label: np.ndarray) -> np.ndarray:
    """Label image ``(H, W) int`` -> ``(H, W, 3) uint8`` with :func:`label_palette`."""
    return label_palette()[np.asarray(label)]
