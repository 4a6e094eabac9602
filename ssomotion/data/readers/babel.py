"""BABEL action labels for AMASS sequences (JSON).

A BABEL file is either a whole split (``{sid: record}``) or one record. A record has
``frame_ann`` and/or ``seq_ann``, each ``{"labels": [segment, ...]}`` (``frame_ann`` may be
null), a segment ``{"act_cat": [str, ...], "start_t": s, "end_t": s}`` (times in seconds;
``seq_ann`` segments cover the whole sequence and need no times), and usually ``feat_p``,
the AMASS file it labels, and ``dur``.

Labels fold onto the model's actions (:data:`ssomotion.data.labels.LABEL_FOLD`): walk, turn
(-> walk), sit, stand up, lie; others are dropped. Frames without a kept label are cut out,
so a sequence becomes separate clips.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ssomotion.data.labels import fold_label, pick
from ssomotion.errors import InputFileError


@dataclass(frozen=True)
class BabelSequence:
    """The labels of one sequence.

    Attributes:
        sid: BABEL sequence id ("" for a bare record).
        feat_p: the AMASS file it labels ("" when unknown).
        duration: seconds (None when unknown).
        segments: ``(start_t, end_t, actions)`` with the folded, kept actions.
    """

    sid: str
    feat_p: str
    duration: float | None
    segments: tuple[tuple[float, float, tuple[str, ...]], ...]

    def frame_actions(self, n_frames: int, fps: float) -> tuple[str, ...]:
        """One model action per frame (frame ``i`` at ``i / fps`` s), "" where none."""
        t = np.arange(n_frames) / fps
        labels: list[list[str]] = [[] for _ in range(n_frames)]
        for start, end, acts in self.segments:
            for i in np.flatnonzero((t >= start) & (t <= end)):
                labels[i].extend(acts)
        return tuple(pick(ls) for ls in labels)


def _segments(ann, path, what: str, whole: float | None) -> list[tuple[float, float, tuple[str, ...]]]:
    if ann is None:
        return []
    if not isinstance(ann, dict) or not isinstance(ann.get("labels"), list):
        raise InputFileError(path, f"BABEL {what} must be an object with a 'labels' list")
    out = []
    for k, seg in enumerate(ann["labels"]):
        if not isinstance(seg, dict) or not isinstance(seg.get("act_cat", []), (list, type(None))):
            raise InputFileError(path, f"BABEL {what} label {k}: expected {{'act_cat': [..], 'start_t', 'end_t'}}")
        acts = tuple(a for a in (fold_label(c) for c in (seg.get("act_cat") or [])) if a)
        if not acts:
            continue
        try:
            start = float(seg.get("start_t", 0.0))
            end = float(seg["end_t"]) if "end_t" in seg else (whole if whole is not None else np.inf)
        except (TypeError, ValueError):
            raise InputFileError(path, f"BABEL {what} label {k}: start_t / end_t must be numbers") from None
        if not (np.isfinite(start) and end >= start):
            raise InputFileError(path, f"BABEL {what} label {k}: bad times {start}..{end}")
        out.append((start, end, acts))
    return out


def parse_babel_record(record, path: str | Path = "<babel>", sid: str = "") -> BabelSequence:
    """One BABEL record; frame-level labels win, sequence-level labels are used only when a
    record has no frame labels."""
    if not isinstance(record, dict) or not ({"frame_ann", "seq_ann"} & set(record)):
        raise InputFileError(path, f"BABEL record {sid or ''}: expected 'frame_ann' or 'seq_ann'".replace("  ", " "))
    dur = record.get("dur")
    dur = float(dur) if isinstance(dur, (int, float)) else None
    segs = _segments(record.get("frame_ann"), path, "frame_ann", dur)
    if not segs and record.get("frame_ann") is None:
        segs = _segments(record.get("seq_ann"), path, "seq_ann", dur)
    return BabelSequence(sid=str(sid), feat_p=str(record.get("feat_p", "")), duration=dur, segments=tuple(segs))


def read_babel(path: str | Path) -> list[BabelSequence]:
    """All sequences of a BABEL JSON file (a split or one record)."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise InputFileError(path, "no such BABEL file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise InputFileError(path, f"not a readable BABEL JSON file ({type(e).__name__}: {e})") from None
    if isinstance(data, dict) and ({"frame_ann", "seq_ann"} & set(data)):
        return [parse_babel_record(data, path)]
    if not isinstance(data, dict) or not data:
        raise InputFileError(path, "not a BABEL file: expected an object of sequence records")
    return [parse_babel_record(rec, path, sid) for sid, rec in data.items()]
