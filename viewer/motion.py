"""Motions the viewer plays: :class:`MotionTrack`, read from any motion file ssomotion
writes through :func:`ssomotion.body.motion_file.read_motion_file` (the one motion file
format, older files included; its docstring lists the entries).

The viewer uses ``params`` ``(T, 69)``; ``joints`` ``(T, 22, 3)`` when the file has them
(computed with the body model when absent); ``fps``; ``round_frames`` and ``history`` (the
viewer's "step round": frames per synthesis round and history frames each round carries
over, defaults 30 and 5 as in the paper) and the entries :data:`META_KEYS` (``action``,
``task``, ``instruction``, ``scene``, ``seed``, ``checkpoint``).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ssomotion.conventions import FPS, HISTORY_FRAMES, MOTION_DIM, NUM_BODY_JOINTS, ROUND_FRAMES  # noqa: F401

META_KEYS = ("action", "task", "instruction", "scene", "seed", "checkpoint")


@dataclass(frozen=True, eq=False)
class MotionTrack:
    """A motion to play.

    Attributes:
        params: ``(T, 69) float32`` body parameters per frame.
        joints: ``(T, 22, 3) float32`` world joints, or None until computed.
        fps: frames per second of the motion.
        round_frames: frames per synthesis round (S; for "step round").
        history: history frames of each round (H): round ``k`` covers frames
            ``k (S - H) .. k (S - H) + S - 1``, its first ``H`` frames the end of round ``k - 1``.
        meta: the file's other entries (``action``, ``task``, ``instruction``, ...), as str/float.
        source: the file, or None for a motion made in the session (a rollout).
    """

    params: np.ndarray
    joints: np.ndarray | None = None
    fps: float = float(FPS)
    round_frames: int = ROUND_FRAMES
    history: int = HISTORY_FRAMES
    meta: dict[str, Any] = field(default_factory=dict)
    source: Path | None = None

    def __len__(self) -> int:
        return len(self.params)

    @property
    def name(self) -> str:
        return self.source.name if self.source else "rollout"

    @property
    def round_stride(self) -> int:
        """New frames per round, ``S - H``: rounds start at multiples of it."""
        return max(1, self.round_frames - self.history)

    def round_start(self, k: int) -> int:
        """First frame of round ``k`` (the frame its body frame is anchored at)."""
        return int(k) * self.round_stride

    def round_of(self, index: int) -> int:
        """The last round that starts at or before frame ``index``."""
        return max(0, int(index)) // self.round_stride

    @property
    def num_rounds(self) -> int:
        """Rounds that start within the motion."""
        return (len(self) - 1) // self.round_stride + 1 if len(self) else 0

    def frame_action(self, index: int) -> str:
        """The action at frame ``index``: from a per-frame ``action`` array (synthesis writes
        one name per frame), a single ``action`` string, or ``""``."""
        a = self.meta.get("action")
        if isinstance(a, list):
            return str(a[index]) if len(a) == len(self) else ""
        return str(a) if a else ""

    def with_joints(self, joints: np.ndarray) -> "MotionTrack":
        return replace(self, joints=np.asarray(joints, np.float32))

    def appended(self, params: np.ndarray, joints: np.ndarray | None) -> "MotionTrack":
        """A copy with frames ``params`` ``(N, 69)`` (and their joints) appended."""
        p = np.concatenate([self.params, np.asarray(params, np.float32).reshape(-1, MOTION_DIM)])
        j = None
        if self.joints is not None and joints is not None:
            j = np.concatenate([self.joints, np.asarray(joints, np.float32).reshape(-1, NUM_BODY_JOINTS, 3)])
        return replace(self, params=p, joints=j)


def load_motion(path: str | Path) -> MotionTrack:
    """Read a motion ``.npz``; raises :class:`~ssomotion.errors.InputFileError` naming the file and the problem."""
    from ssomotion.body.motion_file import read_motion_file

    f = read_motion_file(path)
    meta = {k: f.value(k) for k in META_KEYS if k in f.meta}
    if "action" not in meta and any(f.motion.actions):
        meta["action"] = list(f.motion.actions)
    return MotionTrack(
        params=np.array(f.motion.params, np.float32), joints=None if f.joints is None else np.array(f.joints, np.float32),
        fps=f.motion.fps, round_frames=f.round_frames, history=f.history, meta=meta, source=f.path,
    )  # fmt: skip
