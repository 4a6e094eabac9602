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


# --------------------------------------------------------------------------- per-frame profile
class PenetrationProfile:
    """Penetration of every frame of a motion: ``counts (T,)`` penetrating vertices and, when
    the probe measures it, ``depth (T,)`` the deepest one (metres; None for the SSO probe)."""

    def __init__(self, counts: np.ndarray, depth: np.ndarray | None, kind: str = ""):
        self.counts = np.asarray(counts, np.int64)
        self.depth = None if depth is None else np.asarray(depth, np.float32)
        self.kind = kind

    def __len__(self) -> int:
        return len(self.counts)

    @property
    def worst(self) -> int:
        """The worst frame (deepest vertex, else most vertices inside), -1 when none penetrates."""
        if not len(self.counts) or not self.counts.any():
            return -1
        score = self.depth if self.depth is not None else self.counts
        return int(np.argmax(score))

    @property
    def penetrating_frames(self) -> int:
        return int((self.counts > 0).sum())

    def describe(self, index: int | None = None) -> str:
        """``"frame 38: 152 vertices, 4.1 cm deep"`` for ``index`` (default: the worst frame)."""
        i = self.worst if index is None else int(index)
        if i < 0:
            return "no penetration in any frame"
        deep = f", {100 * float(self.depth[i]):.1f} cm deep" if self.depth is not None else ""
        return f"frame {i + 1}: {int(self.counts[i])} vertices{deep}"


def penetration_profile(params: np.ndarray, body, probe: Probe, batch: int = 32,
                        cancelled: Callable[[], bool] | None = None) -> PenetrationProfile | None:
    """Pose ``params (T, 69)`` with ``body`` in batches and probe every frame's vertices
    (None when ``cancelled()`` says so between batches)."""
    params = np.asarray(params, np.float32).reshape(-1, 69)
    counts = np.zeros(len(params), np.int64)
    depth: np.ndarray | None = np.zeros(len(params), np.float32)
    for a in range(0, len(params), batch):
        if cancelled is not None and cancelled():
            return None
        verts, _ = body.pose(params[a : a + batch])
        n, v = verts.shape[:2]
        inside, d = probe(verts.reshape(-1, 3))
        inside = np.asarray(inside, bool).reshape(n, v)
        counts[a : a + n] = inside.sum(1)
        if d is None:
            depth = None
        elif depth is not None:
            depth[a : a + n] = np.where(inside, np.asarray(d, np.float32).reshape(n, v), 0.0).max(1)
    return PenetrationProfile(counts, depth, getattr(probe, "kind", ""))
