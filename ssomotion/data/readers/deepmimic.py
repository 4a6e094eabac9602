"""DeepMimic motion clips (the 15-body ``humanoid3d`` character; JSON ``{"Loop", "Frames"}``).

Each frame is 44 numbers: duration (s), root position (3), root quaternion (w, x, y, z),
chest quat, neck quat, right hip quat, right knee angle, right ankle quat, right shoulder
quat, right elbow angle, then left hip quat, knee angle, ankle quat, shoulder quat, elbow
angle. Y is up and the character faces +x (its right is +z). Quaternions are each joint's
rotation relative to its parent (the root's: world); knees and elbows are revolute about
their local z axis (knee flexion negative, elbow flexion positive). Lengths are metres.

The skeleton below (joint offsets from the parent) is the humanoid3d character's.
``"Loop": "wrap"`` clips are one cycle; :func:`unroll` repeats them, carrying the root's
displacement and turn from cycle to cycle.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from ssomotion.body.motion import Motion
from ssomotion.data.kinematics import chain_fk
from ssomotion.data.retarget import Retargeter, SkeletonClip
from ssomotion.data.rotations import rot_axis
from ssomotion.errors import InputFileError

#: Joints in frame order: (name, parent, offset from the parent (x fwd, y up, z right),
#: degrees of freedom: 4 = quaternion, 1 = revolute about z).
JOINTS: tuple[tuple[str, int, tuple[float, float, float], int], ...] = (
    ("root", -1, (0.0, 0.0, 0.0), 4),
    ("chest", 0, (0.0, 0.236151, 0.0), 4),
    ("neck", 1, (0.0, 0.223894, 0.0), 4),
    ("right_hip", 0, (0.0, 0.0, 0.084887), 4),
    ("right_knee", 3, (0.0, -0.421546, 0.0), 1),
    ("right_ankle", 4, (0.0, -0.40987, 0.0), 4),
    ("right_shoulder", 1, (-0.02405, 0.2435, 0.18311), 4),
    ("right_elbow", 6, (0.0, -0.274788, 0.0), 1),
    ("left_hip", 0, (0.0, 0.0, -0.084887), 4),
    ("left_knee", 8, (0.0, -0.421546, 0.0), 1),
    ("left_ankle", 9, (0.0, -0.40987, 0.0), 4),
    ("left_shoulder", 1, (-0.02405, 0.2435, -0.18311), 4),
    ("left_elbow", 11, (0.0, -0.274788, 0.0), 1),
)
NAMES = tuple(j[0] for j in JOINTS)
PARENTS = np.array([j[1] for j in JOINTS], dtype=np.int64)
OFFSETS = np.array([j[2] for j in JOINTS], dtype=np.float64)
FRAME_SIZE = 1 + 3 + sum(j[3] for j in JOINTS)  # 44
#: Forearm to the wrist (the hand's centre).
WRIST_OFFSET = np.array([0.0, -0.258947, 0.0])
UP = np.array([0.0, 1.0, 0.0])

#: SMPL-X body joint -> DeepMimic joint (None: keeps its parent's orientation).
JOINT_MAP = {
    "pelvis": "root", "spine1": None, "spine2": None, "spine3": "chest", "neck": "neck", "head": None,
    "left_hip": "left_hip", "left_knee": "left_knee", "left_ankle": "left_ankle", "left_foot": None,
    "right_hip": "right_hip", "right_knee": "right_knee", "right_ankle": "right_ankle", "right_foot": None,
    "left_collar": None, "left_shoulder": "left_shoulder", "left_elbow": "left_elbow", "left_wrist": None,
    "right_collar": None, "right_shoulder": "right_shoulder", "right_elbow": "right_elbow", "right_wrist": None,
}  # fmt: skip
#: Knees bend by negative angles about z (flexion axis -z), elbows by positive ones.
HINGES = {"left_knee": (0.0, 0.0, -1.0), "right_knee": (0.0, 0.0, -1.0),
          "left_elbow": (0.0, 0.0, 1.0), "right_elbow": (0.0, 0.0, 1.0)}  # fmt: skip


@dataclass(frozen=True)
class DeepMimicClip:
    """A parsed clip: ``local (F, 13, 3, 3)`` joint rotations (the root's in the world),
    ``root (F, 3)`` root positions, ``durations (F,)`` seconds, ``loop`` (``wrap``/``none``)."""

    local: np.ndarray
    root: np.ndarray
    durations: np.ndarray
    loop: str
    path: Path | None = None

    @property
    def fps(self) -> float:
        d = self.durations[:-1] if len(self.durations) > 1 else self.durations
        return float(1.0 / np.median(d))

    def skeleton_clip(self) -> SkeletonClip:
        """World rotations and positions (DeepMimic axes and metres)."""
        n = len(self.root)
        trans = np.broadcast_to(OFFSETS, (n, len(NAMES), 3)).copy()
        trans[:, 0] = self.root
        rots, pos = chain_fk(self.local, trans, PARENTS)
        return SkeletonClip(names=NAMES, rest=_rest(), rotations=rots, positions=pos, fps=self.fps, up=UP,
                            ends=_ends(), floor=0.0)  # fmt: skip


def _rest() -> np.ndarray:
    pos = np.zeros((len(NAMES), 3))
    for j, p in enumerate(PARENTS):
        pos[j] = OFFSETS[j] + (pos[p] if p >= 0 else 0.0)
    return pos


def _ends() -> dict:
    rest = _rest()
    # Upright head, flat feet: the DeepMimic rest is SMPL-X's natural rest there.
    ends = {"neck": None, "left_ankle": None, "right_ankle": None}
    for side in ("left", "right"):
        ends[f"{side}_elbow"] = rest[NAMES.index(f"{side}_elbow")] + WRIST_OFFSET
    return ends


def parse_deepmimic(data, path: str | Path = "<deepmimic>") -> DeepMimicClip:
    """Parse the decoded JSON of a clip; :class:`InputFileError` naming what is wrong."""
    if not isinstance(data, dict) or "Frames" not in data:
        raise InputFileError(path, "not a DeepMimic clip: expected a JSON object with 'Frames'")
    try:
        frames = np.array(data["Frames"], dtype=np.float64)
    except (TypeError, ValueError):
        raise InputFileError(path, "DeepMimic 'Frames' must be a list of equal-length number lists") from None
    if frames.ndim != 2 or len(frames) == 0:
        raise InputFileError(path, "zero-length clip: 'Frames' is empty" if frames.size == 0 else "DeepMimic 'Frames' must be a 2-D list")
    if frames.shape[1] != FRAME_SIZE:
        raise InputFileError(path, f"DeepMimic frames have {frames.shape[1]} numbers; the humanoid3d character needs {FRAME_SIZE}")
    bad = np.flatnonzero(~np.isfinite(frames).all(axis=1))
    if len(bad):
        raise InputFileError(path, f"{len(bad)} frame(s) with NaN or infinite values (first: frame {bad[0]})")
    if (frames[:-1, 0] <= 0).any():
        raise InputFileError(path, "frame durations must be > 0 seconds")
    n = len(frames)
    local = np.empty((n, len(NAMES), 3, 3))
    col = 4
    for j, (_, _, _, dof) in enumerate(JOINTS):
        if j == 0:
            q, col = frames[:, 4:8], 8
        elif dof == 4:
            q, col = frames[:, col : col + 4], col + 4
        else:
            local[:, j], col = rot_axis("z", frames[:, col]), col + 1
            continue
        norm = np.linalg.norm(q, axis=1)
        if (norm < 1e-6).any():
            raise InputFileError(path, f"joint {NAMES[j]!r}: zero quaternion")
        local[:, j] = Rotation.from_quat(q[:, [1, 2, 3, 0]] / norm[:, None]).as_matrix()  # (w,x,y,z) -> (x,y,z,w)
    return DeepMimicClip(local=local, root=frames[:, 1:4].copy(), durations=frames[:, 0].copy(),
                         loop=str(data.get("Loop", "none")), path=Path(path))  # fmt: skip


def read_deepmimic(path: str | Path) -> DeepMimicClip:
    """Read a DeepMimic ``.txt`` (JSON) clip."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise InputFileError(path, "no such DeepMimic file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise InputFileError(path, f"not a readable DeepMimic JSON file ({type(e).__name__}: {e})") from None
    return parse_deepmimic(data, path)


def _heading(rots: np.ndarray) -> np.ndarray:
    """Yaw about +y of the root's forward (+x) axis, radians, for ``(..., 3, 3)``."""
    fwd = rots[..., :, 0]
    return np.arctan2(-fwd[..., 2], fwd[..., 0])


def unroll(clip: SkeletonClip, cycles: int) -> SkeletonClip:
    """A looping (one-cycle) clip repeated ``cycles`` times: each copy starts where the
    previous one ended, turned by the cycle's change of heading about the vertical. The
    last frame of a cycle equals the first of the next and is dropped."""
    if cycles <= 1:
        return clip
    rots, pos = [clip.rotations], [clip.positions]
    start_yaw, end_yaw = _heading(clip.rotations[0, 0]), _heading(clip.rotations[-1, 0])
    turn = rot_axis("y", end_yaw - start_yaw)
    first_root = clip.positions[0, 0] * [1.0, 0.0, 1.0]
    r_acc, end = np.eye(3), clip.positions[-1, 0] * [1.0, 0.0, 1.0]
    for _ in range(cycles - 1):
        r_acc = turn @ r_acc
        rots.append((r_acc @ clip.rotations)[1:])
        pos.append(((clip.positions - first_root) @ r_acc.T + end)[1:])
        end = pos[-1][-1, 0] * [1.0, 0.0, 1.0]
    return SkeletonClip(clip.names, clip.rest, np.concatenate(rots), np.concatenate(pos), clip.fps, clip.up, clip.ends, clip.floor)


def reverse(clip: SkeletonClip) -> SkeletonClip:
    """The clip played backwards."""
    return SkeletonClip(clip.names, clip.rest, clip.rotations[::-1].copy(), clip.positions[::-1].copy(), clip.fps, clip.up,
                        clip.ends, clip.floor)  # fmt: skip


def deepmimic_retargeter(body_model) -> Retargeter:
    """The humanoid3d -> SMPL-X :class:`~ssomotion.data.retarget.Retargeter`."""
    return Retargeter(NAMES, _rest(), UP, _ends(), JOINT_MAP, body_model, hinges=HINGES)


#: The clips of ``deepmimic/`` used for the corpus: file -> (action, cycles to unroll,
#: also add the time-reversed clip with this action). 'run' is locomotion: folded into walk.
CORPUS_CLIPS = {
    "humanoid3d_walk.txt": ("walk", 5, None),
    "humanoid3d_run.txt": ("walk", 6, None),
    "walker/0walk_forward.txt": ("walk", 5, None),
    "walker/turn_left0.txt": ("walk", 4, None),
    "walker/turn_left1.txt": ("walk", 4, None),
    "walker/turn_right0.txt": ("walk", 4, None),
    "walker/turn_right1.txt": ("walk", 4, None),
    "humanoid3d_getup_faceup.txt": ("stand_up", 1, "lie"),
    "humanoid3d_getup_facedown.txt": ("stand_up", 1, "lie"),
}


def read_deepmimic_motions(path: str | Path, body_model, action: str = "", cycles: int = 1,
                           reversed_action: str | None = None, retargeter: Retargeter | None = None) -> list[Motion]:  # fmt: skip
    """Read a clip and retarget it onto ``body_model``: one 30 fps
    :class:`~ssomotion.body.motion.Motion` (a looping clip unrolled ``cycles`` times), and
    with ``reversed_action`` also the clip played backwards under that label (a get-up
    played backwards is a real source of lying down)."""
    path = Path(path)
    retargeter = retargeter or deepmimic_retargeter(body_model)
    clip = read_deepmimic(path).skeleton_clip()
    if cycles > 1:
        clip = unroll(clip, cycles)
    out = []
    variants = [(clip, action, "")] + ([(reverse(clip), reversed_action, " reversed")] if reversed_action else [])
    # get-ups lie on the floor: a slowly varying floor shift keeps the lying body on it too
    floor = "constant" if action in ("", "walk") else "drift"
    for c, act, tag in variants:
        m = retargeter(c, source=f"deepmimic:{path.name}{tag}", floor=floor)
        out.append(m.replace(actions=(act,) * len(m)) if act else m)
    return out
