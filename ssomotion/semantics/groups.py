"""Label groups: which global classes play one role (the floor, the room's structure).

Groups are written here once, as class names of the global vocabulary; :func:`label_mask`
turns one into a lookup table over label ids.
"""

from __future__ import annotations

import numpy as np

from ssomotion.semantics.vocab import GLOBAL, Vocabulary

#: Classes that are the floor one stands on (the floor half-space of the penetration
#: measure, the floor height of navigation).
FLOOR_CLASSES: tuple[str, ...] = ("floor", "floor_mat", "rug", "mat")

#: Classes that close a room from above; left out of solid filling so a room's air stays free.
CEILING_CLASSES: tuple[str, ...] = ("ceiling",)


def label_mask(names: tuple[str, ...], vocabulary: Vocabulary = GLOBAL) -> np.ndarray:
    """``(len(vocabulary),) bool``: True for the ids of the ``names`` the vocabulary has."""
    mask = np.zeros(len(vocabulary), bool)
    for n in names:
        if n in vocabulary.index:
            mask[vocabulary.index[n]] = True
    return mask


__all__ = ["FLOOR_CLASSES", "CEILING_CLASSES", "label_mask"]
