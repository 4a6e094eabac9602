"""Label groups: which global classes play one role (the floor, the room's structure, the
seats). The library and the viewer read them from here.

Groups are written here once, as class names of the global vocabulary (a few object
categories that are no vocabulary class, such as ``armchair``, are listed too: an object's
category is matched against the same groups); :func:`label_mask` turns one into a lookup
table over label ids.
"""

from __future__ import annotations

import numpy as np

from ssomotion.semantics.vocab import GLOBAL, Vocabulary

#: Classes that are the floor one stands on (the floor half-space of the penetration
#: measure, the floor height of navigation).
FLOOR_CLASSES: tuple[str, ...] = ("floor", "floor_mat", "rug", "mat")

#: Classes a body can stand and walk on: the floor and stairs (a click on them in the
#: viewer is a floor goal).
WALKABLE_CLASSES: tuple[str, ...] = FLOOR_CLASSES + ("stairs", "stair")

#: Classes that close a room from above; left out of solid filling so a room's air stays free.
CEILING_CLASSES: tuple[str, ...] = ("ceiling",)

#: The room itself, and what is fixed to it: never an object to walk to or interact with
#: (doors, windows, pictures, mirrors, whiteboards and lighting -- mpcat40's class of lamps --
#: are: one walks up to them).
STRUCTURE_CLASSES: tuple[str, ...] = (
    "void", "unknown", "unlabeled", "misc", "wall", "floor", "ceiling", "floor_mat", "rug", "mat", "beam", "column",
    "pillar", "other_structure", "stairs", "stair", "railing", "handrail", "vent", "blinds", "curtain", "board_panel",
    "panel", "switch", "wall-plug", "pipe", "logo",
)  # fmt: skip

#: The room's walls and what covers them: the faces a wall cut-away may hide.
WALL_CLASSES: tuple[str, ...] = ("wall", "ceiling", "column", "pillar", "beam", "blinds", "curtain", "window", "door")

#: Things to sit on (the SSO seat finder, the viewer's sit goals).
SEAT_CLASSES: tuple[str, ...] = ("chair", "armchair", "sofa", "couch", "stool", "bench", "seating", "bed", "toilet",
                                 "beanbag")

#: Things to lie on.
LIE_CLASSES: tuple[str, ...] = ("bed", "sofa", "couch")


def label_mask(names: tuple[str, ...], vocabulary: Vocabulary = GLOBAL) -> np.ndarray:
    """``(len(vocabulary),) bool``: True for the ids of the ``names`` the vocabulary has."""
    mask = np.zeros(len(vocabulary), bool)
    for n in names:
        if n in vocabulary.index:
            mask[vocabulary.index[n]] = True
    return mask


__all__ = ["FLOOR_CLASSES", "WALKABLE_CLASSES", "CEILING_CLASSES", "STRUCTURE_CLASSES", "WALL_CLASSES", "SEAT_CLASSES",
           "LIE_CLASSES", "label_mask"]
