"""Action labels: the model's four actions, dataset label names folded onto them, and a
simple per-frame labeller for unannotated locomotion capture."""

from __future__ import annotations

import numpy as np

from ssomotion.body.motion import ACTIONS
from ssomotion.conventions import FPS

#: Action id of each label (the ``action`` arrays of the corpora): 0 walk, 1 sit,
#: 2 stand_up, 3 lie.
ACTION_ID = {a: i for i, a in enumerate(ACTIONS)}

#: Dataset label names (BABEL ``act_cat``, HUMANISE ``action``) -> model action. 'turn' is
#: part of walking; everything else is dropped.
LABEL_FOLD = {
    "walk": "walk", "turn": "walk", "walking": "walk",
    "sit": "sit", "sit down": "sit", "sitting down": "sit",
    "stand up": "stand_up", "stand_up": "stand_up", "standing up": "stand_up", "get up": "stand_up",
    "lie": "lie", "lie down": "lie", "lying down": "lie", "lying": "lie",
}  # fmt: skip
#: When one frame carries several kept labels, the transition wins over walking.
PRIORITY = ("sit", "stand_up", "lie", "walk")


def fold_label(name: str) -> str:
    """Model action of a dataset label, or "" when it is not one of the four."""
    return LABEL_FOLD.get(" ".join(str(name).lower().replace("_", " ").split()), "")


def pick(labels) -> str:
    """The one action for a frame carrying ``labels`` (already folded; "" ignored)."""
    kept = {a for a in labels if a}
    for a in PRIORITY:
        if a in kept:
            return a
    return ""


def runs(actions: tuple[str, ...] | list[str]) -> list[tuple[int, int]]:
    """``[(start, stop), ...]`` maximal runs of labelled frames (label != "")."""
    lab = np.array([a != "" for a in actions], dtype=bool)
    if not lab.any():
        return []
    edges = np.flatnonzero(np.diff(np.concatenate([[0], lab.astype(np.int8), [0]])))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2])]


def locomotion_labels(joints: np.ndarray, fps: float = FPS, crouch: float = 0.85, lift: float = 0.40,
                      margin_s: float = 0.3) -> tuple[str, ...]:  # fmt: skip
    """Per-frame 'walk' for a capture of walking (with starts and stops), "" where the body
    does something else: the pelvis lower than ``crouch`` times its median height (a squat,
    a lunge) or a foot joint higher than ``lift`` metres (a kick or a knee lift;
    the ankle of a walking swing leg rises to about 0.3 m); ``margin_s`` seconds
    around such frames are dropped too.

    joints: ``(T, 22, 3)`` world joints, floor at z = 0."""
    pelvis_z = joints[:, 0, 2]
    high_foot = joints[:, [7, 8, 10, 11], 2].max(axis=1)
    odd = (pelvis_z < crouch * np.median(pelvis_z)) | (high_foot > lift)
    m = int(round(margin_s * fps))
    if m and odd.any():
        odd = np.convolve(odd.astype(np.int8), np.ones(2 * m + 1, np.int8), mode="same") > 0
    return tuple("" if o else "walk" for o in odd)
