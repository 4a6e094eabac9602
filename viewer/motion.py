"""Motion files the viewer plays: the synthesis output ``.npz``.

Keys (synthesis writes them; only ``params`` is required here):

* ``params`` ``(T, 69)`` float: global orient axis-angle 3 + body pose 63 + translation 3,
  in the Z-up world (see :mod:`ssomotion.body.model`).
* ``joints`` ``(T, 22, 3)`` float, optional: world joints (computed from ``params`` with the
  body model when absent).
* ``fps`` scalar (default 30), and optional strings / numbers ``action``, ``task``,
  ``instruction``, ``scene``, ``seed``, ``checkpoint``; ``round_frames`` and ``history``
  (ints: frames per synthesis round and history frames each round carries over; the
  viewer's "step round" uses them, defaults 30 and 5 as in the paper).
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ssomotion.conventions import FPS, HISTORY_FRAMES, MOTION_DIM, NUM_BODY_JOINTS, ROUND_FRAMES  # noqa: F401
from ssomotion.errors import InputFileError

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


def _scalar(value: np.ndarray) -> Any:
    v = value.item() if value.size == 1 else value.tolist()
    return v.decode() if isinstance(v, bytes) else v


def _int_entry(path: Path, z, key: str, default: int) -> int:
    """Integer scalar ``key`` of an open ``.npz`` (``default`` when absent)."""
    if key not in z.files:
        return default
    v = np.asarray(z[key])
    if v.size != 1 or not (np.issubdtype(v.dtype, np.integer) or (np.issubdtype(v.dtype, np.floating) and float(v) == int(v))):
        raise InputFileError(path, f"'{key}' must be one integer, got {v.tolist()!r}")
    return int(v.reshape(()))


def load_motion(path: str | Path) -> MotionTrack:
    """Read a motion ``.npz``; raises :class:`InputFileError` naming the file and the problem."""
    path = Path(path)
    if not path.is_file():
        raise InputFileError(path, "no such motion file")
    try:
        with np.load(path, allow_pickle=False) as z:
            if "params" not in z.files:
                raise InputFileError(path, f"not a motion file: no 'params' array (keys: {', '.join(z.files) or 'none'})")
            params = np.asarray(z["params"])
            joints = np.asarray(z["joints"]) if "joints" in z.files else None
            fps = float(z["fps"]) if "fps" in z.files else float(FPS)
            rf = _int_entry(path, z, "round_frames", ROUND_FRAMES)
            hist = _int_entry(path, z, "history", HISTORY_FRAMES)
            meta = {k: _scalar(z[k]) for k in META_KEYS if k in z.files}
    except InputFileError:
        raise
    except (zipfile.BadZipFile, OSError, EOFError, ValueError, TypeError) as e:
        raise InputFileError(path, f"unreadable motion .npz ({type(e).__name__}: {e})") from None
    if params.ndim != 2 or params.shape[1] != MOTION_DIM or len(params) == 0:
        raise InputFileError(path, f"'params' must be (T, {MOTION_DIM}) with T >= 1, got {params.shape}")
    if not np.isfinite(params).all():
        raise InputFileError(path, "'params' contains NaN or infinite values")
    if joints is not None and joints.shape != (len(params), NUM_BODY_JOINTS, 3):
        raise InputFileError(path, f"'joints' must be ({len(params)}, {NUM_BODY_JOINTS}, 3) like 'params', got {joints.shape}")
    if not (np.isfinite(fps) and fps > 0):
        raise InputFileError(path, f"'fps' must be a positive number, got {fps}")
    if rf < 1 or not 0 <= hist < rf:
        raise InputFileError(path, f"'round_frames' must be >= 1 and 'history' in [0, round_frames), got {rf} and {hist}")
    return MotionTrack(
        params=params.astype(np.float32), joints=None if joints is None else joints.astype(np.float32),
        fps=fps, round_frames=rf, history=hist, meta=meta, source=path,
    )  # fmt: skip
