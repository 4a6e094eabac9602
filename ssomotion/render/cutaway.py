"""The wall cut-away: which wall elements to leave out so that the camera sees into the room.

A wall element (face or voxel) is cut when it lies on the camera's side of the room's
centre, seen along the camera's horizontal view direction; a nearly top-down view cuts
nothing (the walls do not hide the floor from above). Modes: ``cutaway`` (that rule),
``hidden`` (every wall element) and ``solid`` (none). Units: metres, world Z up.
"""

from __future__ import annotations

import math

import numpy as np

#: The cut-away modes, the viewer's wall switch.
WALL_MODES: tuple[str, ...] = ("cutaway", "solid", "hidden")


def view_horizontal(position, focal) -> tuple[np.ndarray, bool]:
    """``(unit (2,) horizontal direction from the focal point to the camera, steep)``:
    ``steep`` when the view is nearly top-down (horizontal part under a fifth of the height)."""
    d = np.asarray(position, np.float64) - np.asarray(focal, np.float64)
    horiz = d[:2] / max(float(np.linalg.norm(d[:2])), 1e-9)
    return horiz, bool(np.linalg.norm(d[:2]) < 0.2 * abs(d[2]))


def cut_key(position, focal, mode: str) -> tuple:
    """A key that changes only when the cut does (mode, 5-degree azimuth step, steep or not)."""
    horiz, steep = view_horizontal(position, focal)
    return mode, round(math.degrees(math.atan2(horiz[1], horiz[0])) / 5.0), steep


def cut_direction(position, focal, mode: str) -> np.ndarray | None:
    """The horizontal direction the ``cutaway`` mode cuts along, or None when nothing is cut
    by direction (``solid``, ``hidden`` or a top-down view)."""
    horiz, steep = view_horizontal(position, focal)
    return horiz if mode == "cutaway" and not steep else None


def cut_mask(points: np.ndarray, centre: np.ndarray, horiz: np.ndarray | None, mode: str) -> np.ndarray:
    """``(N,) bool`` wall elements at ``points (N, 3)`` to hide: those on the camera side of
    the room ``centre`` (cut-away, ``horiz`` from :func:`cut_direction`), all (``hidden``)
    or none."""
    if mode == "hidden":
        return np.ones(len(points), bool)
    if horiz is None:
        return np.zeros(len(points), bool)
    return (np.asarray(points)[:, :2] - np.asarray(centre)[:2]) @ horiz > 0.05
