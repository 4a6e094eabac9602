"""The one motion file format: what ``ssomotion synthesize -o`` writes, what ``ssomotion
export``, the viewer and the scripts read, and what a :class:`~ssomotion.body.motion.Motion`
is saved as.

A motion file is an ``.npz`` (written atomically, :func:`ssomotion.io.save_npz`) with
``format`` = :data:`FORMAT` (``"ssomotion.motion/2"``) and

* ``params`` ``(T, 69) float32``: orient (3), body pose (63), translation (3) per frame, in
  the Z-up world (see :mod:`ssomotion.body.motion`); required;
* ``fps`` ``float64`` scalar; required;
* ``action`` ``(T,) str``: per-frame label from :data:`~ssomotion.body.actions.ACTIONS` or
  ``""`` (unlabelled);
* ``source`` ``str``: where the clip came from (free text);
* optional ``betas`` ``(B,) float32`` body shape; ``joints`` ``(T, 22, 3) float32`` world
  joints; ``round_frames`` and ``history`` ``int64``: frames per synthesis round (S) and
  history frames each round carries over (H), read with defaults 30 and 5 when absent;
* any other entry is metadata (:attr:`MotionFile.meta`), kept as written. The synthesis
  output's are ``task (T,) int64``, ``instruction``, ``scene``, ``seed``, ``checkpoint``,
  ``body_model``, ``timeouts (K,) int64`` and, with several samples, ``samples (B, T_max,
  69)`` and ``lengths (B,)``.

:func:`read_motion_file` also reads the files older versions wrote:

* version 1 (``format`` = ``"ssomotion.motion/1"``, ``Motion.save``): ``params``, ``fps``,
  ``actions`` (the per-frame labels, under that name), ``source``, optional ``betas``;
* untagged synthesis outputs (``ssomotion synthesize`` before version 2, the viewer's test
  and bench files): the keys above without ``format`` (``fps`` may be an integer, and
  ``round_frames`` / ``history`` absent in the oldest); only ``params`` is required. An
  ``action`` that is not one label per frame (e.g. one name for the whole clip) is kept as
  metadata.

Every problem is one :class:`~ssomotion.errors.InputFileError` line naming the file and what
was expected.
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ssomotion.body.actions import ACTIONS
from ssomotion.body.motion import Motion
from ssomotion.conventions import HISTORY_FRAMES, MOTION_DIM, NUM_BODY_JOINTS, ROUND_FRAMES
from ssomotion.errors import InputFileError, ValueRangeError
from ssomotion.io import save_npz

FORMAT = "ssomotion.motion/2"
#: The tag of version 1 (:meth:`Motion.save` before version 2); still read.
FORMAT_V1 = "ssomotion.motion/1"
VERSION = 2
#: Entries the format itself defines; every other entry of a file is metadata.
CORE_KEYS = ("format", "params", "fps", "action", "source", "betas", "joints", "round_frames", "history")

_EXPECTED = f"a ssomotion motion .npz (format {FORMAT!r}, or an older one with 'params' (T, {MOTION_DIM}))"
_READ_ERRORS = (zipfile.BadZipFile, OSError, EOFError, ValueError, TypeError, KeyError)


@dataclass(frozen=True, eq=False)
class MotionFile:
    """A motion file's content.

    Attributes:
        motion: the clip (params, fps, per-frame actions, source, betas).
        joints: ``(T, 22, 3) float32`` world joints the file holds, or None.
        round_frames: frames per synthesis round (S; default 30 when the file has none).
        history: history frames each round carries over (H; default 5): round ``k`` covers
            frames ``k (S - H) .. k (S - H) + S - 1``.
        meta: the file's other entries (``instruction``, ``scene``, ``task``, ...) as read.
        path: the file read, or None.
        version: the format version read: 2, 1, or 0 for an untagged synthesis output.
    """

    motion: Motion
    joints: np.ndarray | None = None
    round_frames: int = ROUND_FRAMES
    history: int = HISTORY_FRAMES
    meta: Mapping[str, np.ndarray] = field(default_factory=dict)
    path: Path | None = None
    version: int = VERSION

    def __len__(self) -> int:
        return len(self.motion)

    def value(self, key: str, default: Any = None) -> Any:
        """Metadata entry ``key`` as a plain Python value (str, int, float or a list of
        them), or ``default`` when the file has none."""
        if key not in self.meta:
            return default
        a = np.asarray(self.meta[key])
        v = a.item() if a.ndim == 0 else a.tolist()
        return v.decode() if isinstance(v, bytes) else v


def write_motion_file(path: str | Path, motion: Motion, *, joints: np.ndarray | None = None,
                      round_frames: int | None = None, history: int | None = None,
                      meta: Mapping[str, Any] | None = None) -> Path:
    """Write ``motion`` to ``path`` (.npz) in :data:`FORMAT`, atomically, with its world
    ``joints`` ``(T, 22, 3)``, the synthesis round length / history and ``meta`` entries
    (names not in :data:`CORE_KEYS`; numbers, strings or arrays of them) when given."""
    arrays: dict[str, Any] = dict(
        format=np.array(FORMAT),
        params=motion.params,
        fps=np.float64(motion.fps),
        action=np.array(motion.actions, dtype=np.str_),
        source=np.array(motion.source),
    )
    if motion.betas is not None:
        arrays["betas"] = motion.betas
    if joints is not None:
        joints = np.asarray(joints, np.float32)
        if joints.shape != (len(motion), NUM_BODY_JOINTS, 3):
            raise ValueRangeError(f"joints must be ({len(motion)}, {NUM_BODY_JOINTS}, 3) like the motion, got {joints.shape}")
        arrays["joints"] = joints
    if round_frames is not None or history is not None:
        rf = ROUND_FRAMES if round_frames is None else int(round_frames)
        hist = HISTORY_FRAMES if history is None else int(history)
        if rf < 1 or not 0 <= hist < rf:
            raise ValueRangeError(f"round_frames must be >= 1 and history in [0, round_frames), got {rf} and {hist}")
        arrays.update(round_frames=np.int64(rf), history=np.int64(hist))
    for key, value in (meta or {}).items():
        if key in CORE_KEYS:
            raise ValueRangeError(f"motion file metadata {key!r} clashes with an entry of the format ({', '.join(CORE_KEYS)})")
        a = np.asarray(value)
        if a.dtype == object:
            raise ValueRangeError(f"motion file metadata {key!r} must be numbers or strings, got {type(value).__name__}")
        arrays[key] = a
    return save_npz(path, **arrays)


def read_motion_file(path: str | Path) -> MotionFile:
    """Read any motion ``.npz`` ssomotion writes or wrote (see the module docstring).

    Raises :class:`InputFileError` naming the file and what was expected: no such file, not
    a readable ``.npz``, not a motion file, a format newer than this version reads, wrong
    shapes, NaN or infinite values, labels that are not actions.
    """
    path = Path(path)
    if not path.is_file():
        raise InputFileError(path, "no such motion file")
    try:
        with np.load(path, allow_pickle=False) as z:
            entries = {k: np.asarray(z[k]) for k in z.files}
    except _READ_ERRORS as e:
        raise InputFileError(path, f"not {_EXPECTED}: unreadable ({type(e).__name__}: {e})") from None
    tag = _text(entries["format"]) if "format" in entries else None
    if tag is None:
        version = 0
    elif tag == FORMAT:
        version = 2
    elif tag == FORMAT_V1:
        version = 1
    elif tag.startswith("ssomotion.motion/"):
        raise InputFileError(path, f"motion file format {tag!r} is newer than this ssomotion reads ({FORMAT!r} and older)")
    else:
        raise InputFileError(path, f"not a motion file: format {tag!r}, expected {_EXPECTED}")
    if "params" not in entries:
        if version:
            raise InputFileError(path, "motion file lacks params")
        hint = " (this looks like an AMASS file)" if {"poses", "trans"} <= set(entries) else ""
        raise InputFileError(path, f"not a motion file: expected {_EXPECTED}{hint}; it has {', '.join(entries) or 'no arrays'}")
    labels = "actions" if version == 1 else "action"
    required = {0: (), 1: ("fps", "actions"), 2: ("fps",)}[version]
    missing = [k for k in required if k not in entries]
    if missing:
        raise InputFileError(path, f"motion file lacks {', '.join(missing)}")

    params = entries.pop("params")
    if params.ndim != 2 or params.shape[1] != MOTION_DIM or len(params) == 0:
        raise InputFileError(path, f"'params' must be (T, {MOTION_DIM}) with T >= 1, got {params.shape}")
    if params.dtype.kind not in "iuf":
        raise InputFileError(path, f"'params' must be numbers, got {params.dtype}")
    if not np.isfinite(params).all():
        raise InputFileError(path, "'params' contains NaN or infinite values")
    n = len(params)
    fields: dict[str, Any] = {"source": f"synthesis:{path.name}" if version == 0 else ""}
    if "fps" in entries:
        fps = entries.pop("fps")
        number = fps.size == 1 and fps.dtype.kind in "iuf" and bool(np.isfinite(fps).all())
        if not number or not float(fps.reshape(())) > 0:
            raise InputFileError(path, f"'fps' must be one positive number, got {fps.tolist()!r}")
        fields["fps"] = float(fps.reshape(()))
    if labels in entries:
        names = entries[labels]
        per_frame = names.shape == (n,) and names.dtype.kind in "US"
        valid = per_frame and all(str(a) in ACTIONS or str(a) == "" for a in names)
        if valid:
            fields["actions"] = tuple(str(a) for a in names)
            del entries[labels]
        elif version:  # a tagged file's labels are the clip's; an untagged one's stay metadata
            got = f"shape {names.shape}" if not per_frame else f"{sorted({str(a) for a in names} - set(ACTIONS) - {''})}"
            raise InputFileError(path, f"'{labels}' must be one label per frame ({n}) from {', '.join(ACTIONS)} or '', got {got}")
    if "source" in entries:
        fields["source"] = _text(entries.pop("source"))
    if "betas" in entries:
        betas = entries.pop("betas")
        if betas.ndim != 1 or betas.dtype.kind not in "iuf" or not np.isfinite(betas).all():
            raise InputFileError(path, f"'betas' must be one row of finite numbers, got {betas.shape} {betas.dtype}")
        fields["betas"] = betas
    joints = entries.pop("joints", None)
    if joints is not None:
        if joints.shape != (n, NUM_BODY_JOINTS, 3) or joints.dtype.kind not in "iuf":
            raise InputFileError(path, f"'joints' must be ({n}, {NUM_BODY_JOINTS}, 3) like 'params', got {joints.shape}")
        joints = joints.astype(np.float32)
    rf = _int_entry(path, entries, "round_frames", ROUND_FRAMES)
    hist = _int_entry(path, entries, "history", HISTORY_FRAMES)
    if rf < 1 or not 0 <= hist < rf:
        raise InputFileError(path, f"'round_frames' must be >= 1 and 'history' in [0, round_frames), got {rf} and {hist}")
    entries.pop("format", None)
    try:
        motion = Motion(params, **fields)
    except ValueRangeError as e:
        raise InputFileError(path, str(e)) from None
    return MotionFile(motion, joints, rf, hist, entries, path, version)


def _text(a: np.ndarray) -> str:
    v = a.item() if a.size == 1 else a.tolist()
    return v.decode() if isinstance(v, bytes) else str(v)


def _int_entry(path: Path, entries: dict[str, np.ndarray], key: str, default: int) -> int:
    """Integer scalar ``key`` (removed from ``entries``), ``default`` when absent."""
    if key not in entries:
        return default
    v = entries.pop(key)
    whole = np.issubdtype(v.dtype, np.integer) or (np.issubdtype(v.dtype, np.floating) and bool(np.all(np.mod(v, 1) == 0)))
    if v.size != 1 or not whole:
        raise InputFileError(path, f"'{key}' must be one integer, got {v.tolist()!r}")
    return int(v.reshape(()))
