"""Penetration of every frame of a motion, the floor and the objects apart.

:func:`motion_penetration` poses a motion's body in batches and measures every vertex of
every frame with a :class:`~ssomotion.penetration.measure.PenetrationMeasure`; the
resulting :class:`PenetrationProfile` holds one :class:`PenetrationChannel` for the objects
(furniture, walls) and one for the floor: per frame the deepest vertex (metres) and how many
vertices are deeper than the tolerance.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Protocol

import numpy as np

from ssomotion.conventions import MOTION_DIM
from ssomotion.penetration.measure import PenetrationMeasure

#: The channels of a profile, in read-out order.
CHANNELS: tuple[str, ...] = ("objects", "floor")
#: What the read-outs call each channel.
CHANNEL_TITLES = {"objects": "furniture", "floor": "floor"}


class Poser(Protocol):
    """Anything that poses ``params (T, 69)`` into ``(vertices (T, V, 3), joints)`` numpy arrays
    (the viewer's body, :func:`body_poser` of a :class:`~ssomotion.body.model.BodyModel`)."""

    def pose(self, params: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...


@dataclass(frozen=True)
class PenetrationChannel:
    """One kind of penetration over a motion's frames.

    Attributes:
        name: ``"objects"`` or ``"floor"``.
        depth: ``(T,) float32`` the deepest vertex of each frame, metres (0: none inside).
        count: ``(T,) int64`` vertices deeper than the tolerance in each frame.
    """

    name: str
    depth: np.ndarray
    count: np.ndarray

    @property
    def title(self) -> str:
        return CHANNEL_TITLES.get(self.name, self.name)

    @property
    def worst(self) -> int:
        """The frame with the deepest penetrating vertex, -1 when no frame penetrates."""
        if not len(self.count) or not self.count.any():
            return -1
        return int(np.argmax(np.where(self.count > 0, self.depth, -1.0)))

    @property
    def max_depth(self) -> float:
        """The deepest vertex over all frames, metres."""
        return float(self.depth.max()) if len(self.depth) else 0.0

    @property
    def penetrating_frames(self) -> int:
        return int((self.count > 0).sum())

    def describe(self, index: int | None = None) -> str:
        """``"floor: frame 38, 152 vertices 4.1 cm deep"`` for ``index`` (default: the worst)."""
        i = self.worst if index is None else int(index)
        if i < 0:
            return f"{self.title}: clean"
        if self.count[i] == 0:
            return f"{self.title}: frame {i + 1} clean"
        return f"{self.title}: frame {i + 1}, {int(self.count[i])} vertices {100 * float(self.depth[i]):.1f} cm deep"


@dataclass(frozen=True)
class PenetrationProfile:
    """Per-frame penetration of a motion: :attr:`objects` and :attr:`floor` channels.

    Attributes:
        objects, floor: the two :class:`PenetrationChannel`.
        kind: how the object depth was measured (``"mesh distance"``, ``"SSO voxels"``).
        note: a remark of the measure, e.g. ``"no floor found; floor penetration off"``.
        tolerance: metres; deeper vertices count.
    """

    objects: PenetrationChannel
    floor: PenetrationChannel
    kind: str = ""
    note: str = ""
    tolerance: float = 0.01

    def __len__(self) -> int:
        return len(self.objects.count)

    def channel(self, name: str) -> PenetrationChannel:
        return {"objects": self.objects, "floor": self.floor}[name]

    @property
    def depth(self) -> np.ndarray:
        """``(T,)`` the deepest vertex of each frame, floor or objects, metres."""
        return np.maximum(self.objects.depth, self.floor.depth)

    @property
    def worst(self) -> int:
        """The frame with the deepest penetrating vertex of either channel, -1 when clean."""
        pen = (self.objects.count > 0) | (self.floor.count > 0)
        if not pen.any():
            return -1
        return int(np.argmax(np.where(pen, self.depth, -1.0)))

    @property
    def penetrating_frames(self) -> int:
        return int(((self.objects.count > 0) | (self.floor.count > 0)).sum())

    def describe(self, index: int | None = None) -> str:
        """Both channels at ``index`` (default: each at its own worst frame), one line."""
        parts = [self.objects.describe(index), self.floor.describe(index)]
        if self.note:
            parts.append(self.note)
        return "; ".join(parts)


def body_poser(body) -> Poser:
    """A :class:`Poser` of a :class:`~ssomotion.body.model.BodyModel` (numpy in and out)."""
    import torch

    class _Poser:
        def pose(self, params: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            with torch.no_grad():
                out = body(torch.as_tensor(np.asarray(params, np.float32)))
            return out.vertices.numpy(), out.joints.numpy()

    return _Poser()


def vertex_penetration(vertices: np.ndarray, measure: PenetrationMeasure) -> PenetrationProfile:
    """The profile of posed bodies ``vertices (T, V, 3)`` (metres)."""
    v = np.asarray(vertices, np.float64)
    t, n = v.shape[:2]
    tol = measure.config.tolerance
    chans = []
    for name, d in zip(CHANNELS, measure.depths(v.reshape(-1, 3))):
        d = d.reshape(t, n)
        chans.append(PenetrationChannel(name, d.max(1).astype(np.float32), (d > tol).sum(1).astype(np.int64)))
    return PenetrationProfile(*chans, kind=measure.kind, note=measure.note, tolerance=tol)


def concat_profiles(parts: list[PenetrationProfile]) -> PenetrationProfile:
    """Profiles of consecutive frame ranges joined into one."""
    first = parts[0]
    chans = [PenetrationChannel(name, np.concatenate([p.channel(name).depth for p in parts]),
                                np.concatenate([p.channel(name).count for p in parts])) for name in CHANNELS]
    return PenetrationProfile(*chans, kind=first.kind, note=first.note, tolerance=first.tolerance)


def motion_penetration(params: np.ndarray, poser: Poser, measure: PenetrationMeasure, batch: int = 32,
                       cancelled: Callable[[], bool] | None = None) -> PenetrationProfile | None:
    """Pose ``params (T, 69)`` in batches of ``batch`` frames and measure every vertex;
    None when ``cancelled()`` says so between batches."""
    params = np.asarray(params, np.float32).reshape(-1, MOTION_DIM)
    parts = []
    for a in range(0, len(params), batch):
        if cancelled is not None and cancelled():
            return None
        verts, _ = poser.pose(params[a : a + batch])
        parts.append(vertex_penetration(verts, measure))
    if not parts:
        empty = PenetrationChannel("objects", np.zeros(0, np.float32), np.zeros(0, np.int64))
        return PenetrationProfile(empty, PenetrationChannel("floor", empty.depth, empty.count),
                                  measure.kind, measure.note, measure.config.tolerance)
    return concat_profiles(parts)


__all__ = ["CHANNELS", "CHANNEL_TITLES", "PenetrationChannel", "PenetrationProfile", "Poser", "body_poser", "vertex_penetration",
           "concat_profiles", "motion_penetration"]
