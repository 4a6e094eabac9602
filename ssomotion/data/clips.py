"""The :class:`Clip` (a labelled motion from one source) and the :class:`Issues` collector
that lets a corpus build go on past bad input and report it at the end."""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any, Callable, Iterator

import numpy as np

from ssomotion.body.motion import Motion
from ssomotion.errors import SSOMotionError

log = logging.getLogger(__name__)

#: Source datasets, in the order of the corpora's ``source`` ids.
SOURCES = ("amass", "humanise", "cmu_bvh", "deepmimic", "synthetic")


@dataclass(frozen=True)
class Clip:
    """A motion from one source, 30 fps, Z-up world.

    Attributes:
        id: unique id, ``<source>/<name>`` (e.g. ``cmu_bvh/131_01#0``).
        source: a key of :data:`SOURCES`.
        motion: the clip; ``motion.actions`` labels each frame ("" = no model action).
        meta: source-specific facts (file, scene, seed, ...), JSON-able.
    """

    id: str
    source: str
    motion: Motion
    meta: dict[str, Any] = field(default_factory=dict)


@dataclass
class Issues:
    """Problems met while reading input: one line each, naming the file or clip."""

    lines: list[str] = field(default_factory=list)

    def add(self, message: str) -> None:
        log.warning("%s", message)
        self.lines.append(message)

    def guard(self, fn: Callable[[], Any], default: Any = None) -> Any:
        """Run ``fn``; on a project error record its one-line message and return ``default``."""
        try:
            return fn()
        except SSOMotionError as e:
            self.add(str(e))
            return default

    def __len__(self) -> int:
        return len(self.lines)

    def __iter__(self) -> Iterator[str]:
        return iter(self.lines)


def check_finite(values: np.ndarray, path, clip_id: str) -> None:
    """Raise :class:`~ssomotion.errors.InputFileError` naming ``clip_id`` when any frame of
    ``values (T, ...)`` holds NaN or infinity (the clip is rejected; a build goes on with
    the others)."""
    from ssomotion.errors import InputFileError

    ok = np.isfinite(np.asarray(values, dtype=np.float64).reshape(len(values), -1)).all(axis=1)
    if not ok.all():
        bad = np.flatnonzero(~ok)
        raise InputFileError(path, f"clip {clip_id}: {len(bad)} frame(s) with NaN or infinite values (first: frame {bad[0]}); clip rejected")


def split_by_actions(clip: Clip, min_frames: int = 1) -> list[Clip]:
    """The clip cut into its runs of labelled frames (``#k`` appended to the id), each at
    least ``min_frames`` long."""
    from ssomotion.data.labels import runs

    out = []
    for k, (a, b) in enumerate(runs(clip.motion.actions)):
        if b - a >= min_frames:
            out.append(Clip(f"{clip.id}#{k}", clip.source, clip.motion.slice(a, b), {**clip.meta, "frames": [a, b]}))
    return out
