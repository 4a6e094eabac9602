"""The viewer's side of the project's penetration measure (:mod:`ssomotion.penetration`).

Adapters only, no measuring of its own:

* :func:`build_measure` - :meth:`PenetrationMeasure.of_scene` with its surface BVH built
  now (on the viewer's worker thread), not on the first frame that comes near a surface.
* :class:`BodyDepths` - the per-vertex depths of the one body the view shows now (the
  overlay's red vertices), the furniture and the floor apart, with the measure's tolerance.
* :func:`standing_floor` - where a standing start pose puts its soles: on the measure's
  floor, so that it reads clean in the floor channel before and after synthesis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ssomotion.occupancy.sso import SceneOccupancy
from ssomotion.penetration import CHANNELS, PenetrationMeasure
from ssomotion.penetration.profile import CHANNEL_TITLES
from ssomotion.scene.scene import Scene


def build_measure(occ: SceneOccupancy, scene: Scene | None) -> PenetrationMeasure:
    """The measure of a scene (``scene`` None for SSO-only files), ready to query: its lazy
    surface BVH (open3d, seconds for a room) is built here."""
    return PenetrationMeasure.of_scene(occ, scene).warm()


@dataclass(frozen=True, eq=False)
class BodyDepths:
    """How deep each vertex of one posed body is in the scene.

    Attributes:
        objects: ``(V,) float32`` metres into furniture and walls (0 outside).
        floor: ``(V,) float32`` metres under the floor (0 above, or no floor).
        tolerance: metres; a vertex deeper than this penetrates (the measure's 1 cm).
    """

    objects: np.ndarray
    floor: np.ndarray
    tolerance: float

    @classmethod
    def of(cls, measure: PenetrationMeasure, vertices: np.ndarray) -> "BodyDepths":
        """Measure ``vertices (V, 3)`` (world, metres)."""
        objects, floor = measure.depths(vertices)
        return cls(objects, floor, measure.config.tolerance)

    @classmethod
    def none(cls, n: int) -> "BodyDepths":
        """``n`` vertices outside everything (no scene loaded)."""
        zero = np.zeros(n, np.float32)
        return cls(zero, zero, 0.01)

    def channel(self, name: str) -> np.ndarray:
        """``(V,)`` depths of channel ``name`` (``"objects"`` or ``"floor"``)."""
        return {"objects": self.objects, "floor": self.floor}[name]

    @property
    def depth(self) -> np.ndarray:
        """``(V,) float32`` the deeper of the two channels, metres."""
        return np.maximum(self.objects, self.floor)

    @property
    def penetrating(self) -> np.ndarray:
        """``(V,) bool`` vertices deeper than the tolerance in either channel."""
        return self.depth > self.tolerance

    def count(self, name: str) -> int:
        """Vertices deeper than the tolerance in channel ``name``."""
        return int((self.channel(name) > self.tolerance).sum())

    def summary(self) -> str:
        """``"furniture 0 · floor 152 vertices"`` (the overlay's line)."""
        return " · ".join(f"{CHANNEL_TITLES[c]} {self.count(c)}" for c in CHANNELS) + " vertices"


def standing_floor(picked: float, measure: PenetrationMeasure | None, snap: float) -> float:
    """Height (metres) for the soles of a standing body whose picker found the floor at
    ``picked``: the measure's floor when it lies within ``snap`` metres of ``picked`` (an
    SSO floor's voxel top is half a voxel above the measure's floor, a rug lies on it),
    else ``picked`` (a platform or stairs, or no floor found)."""
    floor = None if measure is None else measure.floor.height
    if floor is not None and abs(picked - floor) <= snap:
        return float(floor)
    return float(picked)
