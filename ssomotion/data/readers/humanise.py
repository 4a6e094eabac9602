"""HUMANISE (Wang et al. 2022): AMASS motions aligned into ScanNet scenes.

``motion.pkl``: a tuple ``(gender, trans (L, 3), orient (L, 3), betas (16,), body_pose
(L, 63), hand_pose (L, 90), jaw (L, 3), eye (L, 6), joints (L, 127, 3))`` at 30 fps, Z up.
``anno.pkl``: a list of dicts ``{action, motion, scene, scene_translation, translation,
rotation, utterance, object_id, object_label, object_semantic_label}``. A motion is placed in
its scene by ``T = Translate(translation) Rz(rotation) Translate(-pelvis_xy(anchor))``, the
anchor being the last frame for walk / sit / lie and the first for stand up.

Pickles are read with a restricted unpickler (numpy arrays, numbers, strings, lists, dicts
only), so a file cannot run code.
"""

from __future__ import annotations

import io
import pickle
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ssomotion.body.motion import Motion
from ssomotion.data.clips import Issues, check_finite
from ssomotion.data.labels import fold_label
from ssomotion.data.readers.amass import keep_mean_shape
from ssomotion.data.rotations import rot_z
from ssomotion.errors import InputFileError

from ssomotion.conventions import FPS  # noqa: E402,F401 - HUMANISE motions are at 30 fps

_ALLOWED = {
    ("numpy", "ndarray"), ("numpy", "dtype"), ("numpy.core.multiarray", "_reconstruct"),
    ("numpy._core.multiarray", "_reconstruct"), ("numpy.core.multiarray", "scalar"),
    ("numpy._core.multiarray", "scalar"), ("collections", "OrderedDict"), ("builtins", "set"),
    ("builtins", "frozenset"), ("builtins", "complex"), ("_codecs", "encode"),
}  # fmt: skip


class _SafeUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str):
        if (module, name) in _ALLOWED:
            return super().find_class(module, name)
        raise pickle.UnpicklingError(f"refusing to load {module}.{name}")


def load_pickle(path: str | Path) -> Any:
    """Unpickle plain data (numpy arrays, numbers, strings, containers) or raise
    :class:`InputFileError`."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise InputFileError(path, "no such file") from None
    except OSError as e:
        raise InputFileError(path, f"unreadable ({e})") from None
    try:
        return _SafeUnpickler(io.BytesIO(data), encoding="latin1").load()
    except Exception as e:  # any unpickling failure
        raise InputFileError(path, f"unreadable pickle ({type(e).__name__}: {e})") from None


@dataclass(frozen=True)
class HumaniseMotion:
    """A ``motion.pkl``: ``params (L, 69)`` float64 (orient, body pose, trans), ``betas``,
    ``gender``, ``joints (L, 127, 3)`` or None."""

    params: np.ndarray
    betas: np.ndarray | None
    gender: str
    joints: np.ndarray | None


@dataclass(frozen=True)
class HumaniseAnnotation:
    """One ``anno.pkl`` entry (see the module docstring); ``action`` folded onto the model's
    actions ("" when it is none of them)."""

    action: str
    motion: str
    scene: str
    scene_translation: np.ndarray
    translation: np.ndarray
    rotation: float
    utterance: str = ""
    object_id: int = -1
    object_label: str = ""
    object_semantic_label: int = -1

    @property
    def anchor_last(self) -> bool:
        """Whether the anchor is the last frame (walk, sit, lie) rather than the first."""
        return self.action != "stand_up"


def read_humanise_motion(path: str | Path) -> HumaniseMotion:
    """Read a HUMANISE ``motion.pkl``."""
    path = Path(path)
    data = load_pickle(path)
    if not isinstance(data, (tuple, list)) or len(data) < 5:
        raise InputFileError(path, "not a HUMANISE motion: expected a tuple (gender, trans, orient, betas, body_pose, ...)")
    gender = data[0].decode() if isinstance(data[0], bytes) else str(data[0])
    try:
        trans, orient, body = (np.asarray(data[i], dtype=np.float64) for i in (1, 2, 4))
        betas = np.asarray(data[3], dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise InputFileError(path, "HUMANISE motion arrays are not numeric") from None
    n = len(trans)
    if n == 0:
        raise InputFileError(path, "zero-length clip (0 frames)")
    if trans.shape != (n, 3) or orient.shape != (n, 3) or body.shape != (n, 63):
        raise InputFileError(path, f"expected trans ({n}, 3), orient ({n}, 3), body_pose ({n}, 63); got {trans.shape}, {orient.shape}, {body.shape}")
    joints = None
    if len(data) >= 9 and data[8] is not None:
        joints = np.asarray(data[8], dtype=np.float64)
        if joints.ndim != 3 or joints.shape[0] != n or joints.shape[2] != 3:
            raise InputFileError(path, f"joints must be ({n}, J, 3), got {joints.shape}")
    return HumaniseMotion(np.concatenate([orient, body, trans], axis=1), betas, gender, joints)


def read_humanise_annotations(path: str | Path) -> list[HumaniseAnnotation]:
    """Read a HUMANISE ``anno.pkl``."""
    path = Path(path)
    data = load_pickle(path)
    if not isinstance(data, (list, tuple)):
        raise InputFileError(path, "not a HUMANISE annotation file: expected a list of dicts")
    out = []
    for k, d in enumerate(data):
        try:
            t = np.asarray(d["translation"], dtype=np.float64).reshape(-1)
            out.append(HumaniseAnnotation(
                action=fold_label(d["action"]), motion=str(d["motion"]), scene=str(d["scene"]),
                scene_translation=np.asarray(d.get("scene_translation", np.zeros(3)), dtype=np.float64).reshape(-1),
                translation=np.pad(t, (0, 3 - len(t))) if len(t) < 3 else t[:3], rotation=float(d["rotation"]),
                utterance=str(d.get("utterance", "")), object_id=int(d.get("object_id", -1)),
                object_label=str(d.get("object_label", "")), object_semantic_label=int(d.get("object_semantic_label", -1)),
            ))  # fmt: skip
        except (KeyError, TypeError, ValueError) as e:
            raise InputFileError(path, f"annotation {k}: expected keys action, motion, scene, translation, rotation ({type(e).__name__}: {e})") from None
    return out


def humanise_transform(motion: Motion, anno: HumaniseAnnotation, body_model) -> tuple[np.ndarray, np.ndarray]:
    """``(R (3, 3), t (3,))`` of the alignment ``x -> R x + t`` = Translate(translation)
    Rz(rotation) Translate(-pelvis_xy at the anchor frame), the pelvis from the body model's
    forward kinematics."""
    anchor = len(motion) - 1 if anno.anchor_last else 0
    pelvis = motion.slice(anchor, anchor + 1).joints(body_model)[0, 0].astype(np.float64)
    r = rot_z(anno.rotation)
    return r, anno.translation - r @ np.array([pelvis[0], pelvis[1], 0.0])


def aligned_motion(hm: HumaniseMotion, anno: HumaniseAnnotation, body_model) -> Motion:
    """The annotated motion in its scene's frame, labelled with the annotation's action."""
    params = keep_mean_shape(hm.params, hm.betas, body_model)
    m = Motion(params, fps=FPS, actions=(anno.action,) * len(params), source=f"humanise:{anno.motion}")
    r, t = humanise_transform(m, anno, body_model)
    return m.transformed(r, t, body_model)


def read_humanise(root: str | Path, body_model, issues: Issues | None = None) -> list[tuple[Motion, HumaniseAnnotation]]:
    """Every annotated motion under ``root`` (``anno.pkl`` files anywhere below it; each
    annotation's ``motion.pkl`` found in a folder named after its ``motion`` id), aligned into
    its scene. Bad files are reported in ``issues`` and skipped; annotations whose action is
    none of the model's four are skipped."""
    root = Path(root)
    issues = issues if issues is not None else Issues()
    motions = {p.parent.name: p for p in sorted(root.rglob("motion.pkl"))}
    out = []
    for anno_path in sorted(root.rglob("anno.pkl")):
        annos = issues.guard(lambda: read_humanise_annotations(anno_path), [])
        for anno in annos:
            if not anno.action:
                continue
            mpath = motions.get(anno.motion) or motions.get(Path(anno.motion).name)
            if mpath is None:
                issues.add(f"{anno_path}: motion {anno.motion!r} has no motion.pkl under {root}")
                continue
            hm = issues.guard(lambda: read_humanise_motion(mpath))
            if hm is None:
                continue
            if issues.guard(lambda: check_finite(hm.params, mpath, f"humanise/{anno.motion}"), False) is False:
                continue
            out.append((aligned_motion(hm, anno, body_model), anno))
    return out
