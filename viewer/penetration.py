"""Which body vertices are inside the scene: from the scene SDF when it exists, else from
the SSO voxels. A probe maps ``vertices (V, 3)`` to ``(inside (V,) bool, depth (V,) float32
metres or None)``; ``kind`` names it for the overlay."""

from __future__ import annotations

import importlib
import logging
from typing import Callable

import numpy as np

from ssomotion.occupancy.sso import SceneOccupancy

log = logging.getLogger(__name__)

Probe = Callable[[np.ndarray], "tuple[np.ndarray, np.ndarray | None]"]


class OccupancyProbe:
    """Penetration from the SSO: a vertex whose voxel is occupied is inside the scene.

    Surfaces are voxels of 4 cm, so a sole resting on the floor would sit in the floor's
    voxel; vertices are tested ``lift`` metres higher (default half a voxel) so that
    contact within that band does not count as penetration.
    """

    kind = "SSO voxels"

    def __init__(self, occ: SceneOccupancy, lift: float | None = None):
        self.occ = occ
        self.lift = occ.voxel_size / 2 if lift is None else float(lift)

    def __call__(self, vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        pts = np.asarray(vertices, np.float64) + (0.0, 0.0, self.lift)
        return self.occ.lookup(self.occ.voxel_of(pts)) >= 0, None


class SdfProbe:
    """Penetration depth from the scene's signed distance field
    (:class:`ssomotion.model.sdf.SceneSDF`, negative inside).

    The SDF's zero level lies on voxel faces, up to a voxel from the true surface (a sole on
    the demo floor reads -1 cm), so a band of ``tolerance`` metres (default 0.3 voxel)
    counts as contact. It must stay well under half a voxel: thin parts (a 4 cm table top)
    are never deeper than that inside.
    """

    kind = "scene SDF"

    def __init__(self, sdf, tolerance: float | None = None):
        self.sdf = sdf
        self.tolerance = 0.3 * sdf.voxel_size if tolerance is None else float(tolerance)

    def __call__(self, vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        d = np.asarray(self.sdf.query_np(np.asarray(vertices, np.float64)), np.float32).reshape(-1)
        inside = d < -self.tolerance
        return inside, np.where(inside, -d, 0.0).astype(np.float32)


def make_penetration_probe(occ: SceneOccupancy):
    """A :class:`SdfProbe` when ``ssomotion.model.sdf.SceneSDF`` is available (built from
    the SSO, about half a second for a room), else the :class:`OccupancyProbe`."""
    try:
        module = importlib.import_module("ssomotion.model.sdf")
        return SdfProbe(module.SceneSDF.from_occupancy(occ))
    except ModuleNotFoundError as e:
        log.debug("no scene SDF module (%s); penetration from the SSO voxels", e)
    except Exception as e:  # another API, a failed build: fall back, but say so
        log.warning("viewer: scene SDF unavailable (%s: %s); penetration from the SSO voxels", type(e).__name__, e)
    return OccupancyProbe(occ)
