"""BVH (Biovision hierarchy) files: hierarchy, offsets, channel orders and frames.

A BVH file has a ``HIERARCHY`` section (a tree of ``ROOT`` / ``JOINT`` blocks, each with an
``OFFSET`` from its parent and a ``CHANNELS`` list, leaves ending in ``End Site`` blocks)
and a ``MOTION`` section (``Frames: N``, ``Frame Time: dt``, then N lines of channel values
in hierarchy order). Rotation channels compose in the order listed, as intrinsic rotations:
``Zrotation Yrotation Xrotation`` means ``R = Rz @ Ry @ Rx`` (degrees); a joint's world
transform is its parent's times ``Translate(offset + position channels) @ R``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from ssomotion.data.clips import check_finite
from ssomotion.data.kinematics import chain_fk
from ssomotion.body.motion import Motion
from ssomotion.body.skeleton import BODY_JOINT_NAMES as _BODY_NAMES, BODY_PARENTS as _BODY_PARENTS
from ssomotion.data.retarget import HINGE_AXES, Blend, Retargeter, SkeletonClip, estimate_hinge_axis
from ssomotion.errors import InputFileError

_CHANNELS = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")


@dataclass(frozen=True)
class BVHSkeleton:
    """The hierarchy of a BVH file, joints in file (depth-first) order.

    Attributes:
        names: ``(J,)`` joint names.
        parents: ``(J,) int64`` parent index, -1 for the root.
        offsets: ``(J, 3) float64`` offset from the parent, file units.
        channels: per joint, its channel names in file order.
        end_sites: ``(J, 3) float64`` offset of the joint's End Site, NaN where it has none.
    """

    names: tuple[str, ...]
    parents: np.ndarray
    offsets: np.ndarray
    channels: tuple[tuple[str, ...], ...]
    end_sites: np.ndarray

    def index(self, name: str) -> int:
        return self.names.index(name)

    @property
    def channel_starts(self) -> np.ndarray:
        """``(J,) int64`` column of each joint's first channel in a frame line."""
        return np.concatenate([[0], np.cumsum([len(c) for c in self.channels])[:-1]]).astype(np.int64)

    def rest_positions(self) -> np.ndarray:
        """``(J, 3)`` joint positions with every channel at zero (the rest pose), file units."""
        pos = np.zeros((len(self.names), 3))
        for j, p in enumerate(self.parents):
            pos[j] = self.offsets[j] + (pos[p] if p >= 0 else 0.0)
        return pos


@dataclass(frozen=True)
class BVHMotion:
    """A BVH file: skeleton plus ``frames (F, C) float64`` channel values and ``frame_time``
    (seconds)."""

    skeleton: BVHSkeleton
    frames: np.ndarray
    frame_time: float
    path: Path | None = None

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    def local_rotations(self) -> np.ndarray:
        """``(F, J, 3, 3)`` each joint's rotation from its rotation channels (identity for a
        joint without any)."""
        sk = self.skeleton
        n = len(self.frames)
        out = np.broadcast_to(np.eye(3), (n, len(sk.names), 3, 3)).copy()
        for j, (chans, start) in enumerate(zip(sk.channels, sk.channel_starts)):
            rot = [(c[0], start + i) for i, c in enumerate(chans) if c.endswith("rotation")]
            if rot:
                order = "".join(a for a, _ in rot).upper()  # upper case = intrinsic
                angles = self.frames[:, [i for _, i in rot]]
                out[:, j] = Rotation.from_euler(order, angles, degrees=True).as_matrix()
        return out

    def local_translations(self) -> np.ndarray:
        """``(F, J, 3)`` each joint's offset plus its position channels."""
        sk = self.skeleton
        out = np.broadcast_to(sk.offsets, (len(self.frames), len(sk.names), 3)).copy()
        for j, (chans, start) in enumerate(zip(sk.channels, sk.channel_starts)):
            for i, c in enumerate(chans):
                if c.endswith("position"):
                    out[:, j, "XYZ".index(c[0])] += self.frames[:, start + i]
        return out

    def forward_kinematics(self) -> tuple[np.ndarray, np.ndarray]:
        """World rotations ``(F, J, 3, 3)`` and positions ``(F, J, 3)`` (file units and axes).

        Vectorised over frames; one step per joint (parents come first in BVH order)."""
        return chain_fk(self.local_rotations(), self.local_translations(), self.skeleton.parents)


_TOKEN = re.compile(r"\S+")


def parse_bvh(text: str, path: str | Path = "<bvh>") -> BVHMotion:
    """Parse BVH text. Raises :class:`InputFileError` naming ``path`` and what is wrong."""
    head, sep, motion = text.partition("MOTION")
    if not sep:
        raise InputFileError(path, "not a BVH file: no MOTION section")
    tokens = _TOKEN.findall(head)
    if not tokens or tokens[0] != "HIERARCHY":
        raise InputFileError(path, "not a BVH file: it does not start with HIERARCHY")
    names: list[str] = []
    parents: list[int] = []
    offsets: list[list[float]] = []
    channels: list[tuple[str, ...]] = []
    end_sites: list[list[float]] = []
    stack: list[int] = []  # joint index per open brace; -2 marks an End Site block
    i = 1

    def number(k: int) -> float:
        try:
            return float(tokens[k])
        except (IndexError, ValueError):
            raise InputFileError(path, f"bad number {tokens[k] if k < len(tokens) else 'EOF'!r} in the hierarchy") from None

    pending: str | None = None
    while i < len(tokens):
        t = tokens[i]
        if t in ("ROOT", "JOINT"):
            if i + 1 >= len(tokens):
                raise InputFileError(path, f"{t} without a name")
            if t == "ROOT" and names:
                raise InputFileError(path, "more than one ROOT: only single-skeleton BVH files are supported")
            pending = "joint:" + tokens[i + 1]
            i += 2
        elif t == "End":
            pending = "end"
            i += 2  # "End Site"
        elif t == "{":
            if pending is None:
                raise InputFileError(path, "unexpected '{' in the hierarchy")
            if pending == "end":
                if not stack or stack[-1] < 0:
                    raise InputFileError(path, "End Site outside a joint")
                stack.append(-2 - stack[-1])  # remember the owner joint
            else:
                names.append(pending[6:])
                parents.append(stack[-1] if stack else -1)
                offsets.append([0.0, 0.0, 0.0])
                channels.append(())
                end_sites.append([np.nan] * 3)
                stack.append(len(names) - 1)
            pending = None
            i += 1
        elif t == "}":
            if not stack:
                raise InputFileError(path, "unbalanced '}' in the hierarchy")
            stack.pop()
            i += 1
        elif t == "OFFSET":
            if not stack:
                raise InputFileError(path, "OFFSET outside a joint")
            vals = [number(i + 1), number(i + 2), number(i + 3)]
            if stack[-1] >= 0:
                offsets[stack[-1]] = vals
            else:
                end_sites[-2 - stack[-1]] = vals
            i += 4
        elif t == "CHANNELS":
            if not stack or stack[-1] < 0:
                raise InputFileError(path, "CHANNELS outside a joint")
            try:
                n = int(tokens[i + 1])
            except (IndexError, ValueError):
                raise InputFileError(path, "CHANNELS without a count") from None
            chans = tuple(tokens[i + 2 : i + 2 + n])
            bad = [c for c in chans if c not in _CHANNELS]
            if len(chans) != n or bad:
                raise InputFileError(path, f"joint {names[stack[-1]]!r}: bad channels {list(chans)} (expected {n} of {', '.join(_CHANNELS)})")
            channels[stack[-1]] = chans
            i += 2 + n
        else:
            raise InputFileError(path, f"unexpected token {t!r} in the hierarchy")
    if stack:
        raise InputFileError(path, "the hierarchy is truncated (unclosed '{')")
    if not names:
        raise InputFileError(path, "the hierarchy has no joints")
    skeleton = BVHSkeleton(
        names=tuple(names), parents=np.array(parents, dtype=np.int64), offsets=np.array(offsets, dtype=np.float64),
        channels=tuple(channels), end_sites=np.array(end_sites, dtype=np.float64),
    )  # fmt: skip
    frames, frame_time = _parse_motion(motion, sum(len(c) for c in channels), path)
    return BVHMotion(skeleton, frames, frame_time, Path(path))


def _parse_motion(text: str, n_channels: int, path: str | Path) -> tuple[np.ndarray, float]:
    lines = text.strip().splitlines()
    m_frames = re.match(r"\s*Frames:\s*(\d+)\s*$", lines[0]) if lines else None
    m_time = re.match(r"\s*Frame\s+Time:\s*([0-9.eE+-]+)\s*$", lines[1]) if len(lines) > 1 else None
    if not m_frames or not m_time:
        raise InputFileError(path, "MOTION section must start with 'Frames: N' and 'Frame Time: dt'")
    n, dt = int(m_frames.group(1)), float(m_time.group(1))
    if not (dt > 0 and np.isfinite(dt)):
        raise InputFileError(path, f"frame time must be > 0 seconds, got {dt}")
    if n == 0:
        raise InputFileError(path, "zero-length clip: Frames: 0")
    rows = [ln for ln in lines[2:] if ln.strip()]
    if len(rows) < n:
        raise InputFileError(path, f"truncated: header says {n} frames, found {len(rows)}")
    split = [r.split() for r in rows[:n]]
    widths = sorted({len(r) for r in split})
    if widths != [n_channels]:
        raise InputFileError(path, f"frame lines have {widths} numbers, the hierarchy has {n_channels} channels")
    try:
        frames = np.array(split, dtype=np.float64)
    except ValueError as e:
        raise InputFileError(path, f"bad number in the frame data ({e})") from None
    return frames, dt


def read_bvh(path: str | Path) -> BVHMotion:
    """Read a ``.bvh`` file (see :func:`parse_bvh`)."""
    path = Path(path)
    try:
        text = path.read_text(errors="strict")
    except FileNotFoundError:
        raise InputFileError(path, "no such BVH file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise InputFileError(path, f"unreadable BVH file ({type(e).__name__}: {e})") from None
    return parse_bvh(text, path)


# ---------------------------------------------------------------------------- to SMPL-X
@dataclass(frozen=True)
class NamingScheme:
    """How one family of BVH files names its joints.

    Attributes:
        name: short identifier.
        joints: SMPL-X body joint -> BVH joint (or :class:`~ssomotion.data.retarget.Blend`).
        ignored: BVH joints that exist in such files but drive nothing of the 22 body joints
            (hip helpers, fingers, thumbs).
        ends: SMPL-X leaf joint -> (BVH joint, use its End Site?) giving the end of that bone.
    """

    name: str
    joints: dict
    ignored: frozenset[str]
    ends: dict[str, tuple[str, bool]]

    def known(self) -> set[str]:
        out = set(self.ignored)
        for src in self.joints.values():
            out.update((src.a, src.b) if isinstance(src, Blend) else (src,))
        return out


def _sided(left: dict[str, str]) -> dict[str, str]:
    """Left-side entries plus their right-side twins (``Left``/``L`` -> ``Right``/``R``)."""
    out = dict(left)
    for k, v in left.items():
        if k.startswith("left_"):
            out["right_" + k[5:]] = v.replace("Left", "Right") if "Left" in v else v.replace("l", "r", 1).replace("L", "R", 1)
    return out


#: CMU files as converted from the ASF skeleton (e.g. ``131_01.bvh``): LeftHip/LeftKnee,
#: lowerback/Chest/Chest2, lowerneck/Neck/Head, LeftCollar/LeftShoulder/LeftElbow/LeftWrist.
CMU_ASF = NamingScheme(
    name="cmu-asf",
    joints=dict(
        pelvis="Hips", spine1="lowerback", spine2="Chest", spine3="Chest2", neck=Blend("lowerneck", "Neck", 0.5), head="Head",
        **_sided(dict(left_hip="LeftHip", left_knee="LeftKnee", left_ankle="LeftAnkle", left_foot="LeftToe",
                      left_collar="LeftCollar", left_shoulder="LeftShoulder", left_elbow="LeftElbow", left_wrist="LeftWrist")),
    ),
    ignored=frozenset({"LHipJoint", "RHipJoint", "lhand", "rhand", "LFingers", "RFingers", "LThumb", "RThumb"}),
    ends={"head": ("Head", True), "left_foot": ("LeftToe", True), "right_foot": ("RightToe", True),
          "left_wrist": ("LFingers", False), "right_wrist": ("RFingers", False)},
)  # fmt: skip

#: CMU files of the MotionBuilder-friendly conversion: LeftUpLeg/LeftLeg/LeftFoot/LeftToeBase,
#: LowerBack/Spine/Spine1, Neck/Neck1/Head, LeftShoulder (collar)/LeftArm/LeftForeArm/LeftHand.
CMU_MB = NamingScheme(
    name="cmu-motionbuilder",
    joints=dict(
        pelvis="Hips", spine1="LowerBack", spine2="Spine", spine3="Spine1", neck=Blend("Neck", "Neck1", 0.5), head="Head",
        **_sided(dict(left_hip="LeftUpLeg", left_knee="LeftLeg", left_ankle="LeftFoot", left_foot="LeftToeBase",
                      left_collar="LeftShoulder", left_shoulder="LeftArm", left_elbow="LeftForeArm", left_wrist="LeftHand")),
    ),
    ignored=frozenset({"LHipJoint", "RHipJoint", "LeftFingerBase", "RightFingerBase", "LeftHandIndex1",
                       "RightHandIndex1", "LThumb", "RThumb"}),
    ends={"head": ("Head", True), "left_foot": ("LeftToeBase", True), "right_foot": ("RightToeBase", True),
          "left_wrist": ("LeftFingerBase", False), "right_wrist": ("RightFingerBase", False)},
)  # fmt: skip

SCHEMES = (CMU_ASF, CMU_MB)


def naming_scheme(bvh: BVHMotion) -> NamingScheme:
    """The scheme that names this file's joints; :class:`InputFileError` listing the joint
    names no scheme knows (or the body joints that are missing)."""
    names = set(bvh.skeleton.names)
    scheme = max(SCHEMES, key=lambda s: len(names & s.known()))
    unknown = sorted(names - scheme.known())
    if unknown:
        raise InputFileError(bvh.path or "<bvh>", f"unknown BVH joint names {unknown} (known: the CMU {' or '.join(s.name for s in SCHEMES)} skeletons)")
    missing = sorted(scheme.known() - scheme.ignored - names)
    if missing:
        raise InputFileError(bvh.path or "<bvh>", f"BVH skeleton lacks joints {missing} of the {scheme.name} skeleton")
    return scheme


def bvh_skeleton_clip(bvh: BVHMotion, scheme: NamingScheme | None = None) -> SkeletonClip:
    """The file's motion as a :class:`~ssomotion.data.retarget.SkeletonClip` (Y up; floor
    estimated from the toes' lowest points)."""
    scheme = scheme or naming_scheme(bvh)
    sk_ = bvh.skeleton
    rest = sk_.rest_positions()
    rots, pos = bvh.forward_kinematics()
    ends = {}
    toe_tips = []
    for leaf, (joint, end_site) in scheme.ends.items():
        j = sk_.index(joint)
        ends[leaf] = rest[j] + (sk_.end_sites[j] if end_site and np.isfinite(sk_.end_sites[j]).all() else 0.0)
        if leaf.endswith("_foot"):
            tip = sk_.end_sites[j] if np.isfinite(sk_.end_sites[j]).all() else np.zeros(3)
            toe_tips.append(pos[:, j] + np.einsum("fij,j->fi", rots[:, j], tip))
    floor = float(np.percentile(np.minimum(*[t[:, 1] for t in toe_tips]), 25.0))
    return SkeletonClip(names=sk_.names, rest=rest, rotations=rots, positions=pos, fps=bvh.fps,
                        up=np.array([0.0, 1.0, 0.0]), ends=ends, floor=floor)  # fmt: skip


def bvh_retargeter(bvh: BVHMotion, body_model, clip: SkeletonClip | None = None) -> Retargeter:
    """A :class:`~ssomotion.data.retarget.Retargeter` for this file's skeleton; the knee
    and elbow flexion axes are estimated from the file's own motion."""
    scheme = naming_scheme(bvh)
    clip = clip or bvh_skeleton_clip(bvh, scheme)
    hinges = {}
    for hinge in HINGE_AXES:
        child = scheme.joints[hinge]
        parent = scheme.joints[_BODY_NAMES[_BODY_PARENTS[_BODY_NAMES.index(hinge)]]]
        hinges[hinge] = estimate_hinge_axis(clip.rotations[:, clip.index(parent)], clip.rotations[:, clip.index(child)])
    return Retargeter(clip.names, clip.rest, clip.up, clip.ends, scheme.joints, body_model, hinges=hinges, anchor="root")


def read_bvh_motion(path: str | Path, body_model, actions=None, source: str = "") -> Motion:
    """Read a CMU-style BVH file and retarget it onto ``body_model``: a 30 fps
    :class:`~ssomotion.body.motion.Motion` (soles on the floor, slow floor drift removed).

    actions: per-frame labels at 30 fps, a callable ``Motion -> labels``, or None
    (unlabelled)."""
    bvh = read_bvh(path)
    check_finite(bvh.frames, path, f"cmu_bvh/{Path(path).stem}")
    scheme = naming_scheme(bvh)
    clip = bvh_skeleton_clip(bvh, scheme)
    motion = bvh_retargeter(bvh, body_model, clip)(clip, source=source or f"bvh:{Path(path).name}", floor="drift")
    if callable(actions):
        actions = actions(motion)
    return motion.replace(actions=tuple(actions)) if actions is not None else motion
