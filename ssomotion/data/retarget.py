"""Retargeting a skeletal motion (BVH, DeepMimic) onto the SMPL-X body by global rotations.

The source skeleton has its own axes, units, bone directions in its rest pose (all joint
rotations identity) and joint names. A :data:`JointMap` says, for each of the 22 SMPL-X body
joints, which source joint drives it: a name, a :class:`Blend` of two source joints (their
world rotations slerped, e.g. three SMPL-X spine joints under one source chest), or ``None``
(the SMPL-X joint keeps its parent's orientation: identity local rotation).

The mapping is by **world** (global) joint rotations::

    G_smplx[j] = A G_src[map(j)] A^T C[j]

``A`` turns the source's axes into SMPL-X's rest axes (x = the body's left, y = up, z =
front), found from the source rest pose (up axis given, left = left hip - right hip).
``C[j]`` is the rest-pose correction: the rotation taking the SMPL-X rest bone directions
of joint ``j`` (to its children; to an end point for leaves) onto the source's rest bone
directions. At the source rest pose the SMPL-X body therefore takes the source's rest pose,
and every bone then turns as its source bone turns. Local rotations follow as
``L[j] = G[parent]^T G[j]``, the global orient as ``W G[0]`` with ``W`` the SMPL-X-to-world
rotation (:data:`~ssomotion.body.rotations.Y_UP_TO_Z_UP_FACING_Y`), so the source's front
becomes world +y at zero heading and its up world +z.

Scale: source lengths are multiplied by SMPL-X leg length / source leg length (hip to knee
to ankle), so strides match the body's legs. The pelvis follows the (scaled) source root
joint, or keeps the SMPL-X hip centre on the source's hip centre (``anchor``). A last
vertical shift puts the body's soles on the floor z = 0 (:func:`floor_offset`,
:func:`floor_drift`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Union

import numpy as np
import torch

from ssomotion.body import skeleton as sk
from ssomotion.body.motion import Motion
from ssomotion.body.rotations import Y_UP_TO_Z_UP_FACING_Y
from ssomotion.conventions import FPS
from ssomotion.data import rotations as rot
from ssomotion.data.kinematics import local_rotations
from ssomotion.errors import ValueRangeError

#: The SMPL-X rest frame -> the Z-up world (an upright body facing +y).
W = Y_UP_TO_Z_UP_FACING_Y.double().numpy()
#: Output frame rate of every reader.
TARGET_FPS = float(FPS)


@dataclass(frozen=True)
class Blend:
    """World rotation ``slerp(G[a], G[b], weight)`` of two source joints; the rest position
    is interpolated the same way."""

    a: str
    b: str
    weight: float


JointSource = Union[str, Blend, None]
#: SMPL-X body joint name -> its source.
JointMap = Mapping[str, JointSource]


@dataclass(frozen=True)
class SkeletonClip:
    """A skeletal motion in its source's own axes and units.

    Attributes:
        names: ``(J,)`` source joint names.
        rest: ``(J, 3)`` rest positions (every rotation identity).
        rotations: ``(F, J, 3, 3)`` world rotations per frame.
        positions: ``(F, J, 3)`` world positions per frame.
        fps: frames per second.
        up: ``(3,)`` the source's up direction.
        ends: SMPL-X joint name -> the source rest position of the end of that joint's bone,
            for joints whose bone ends at no mapped joint: leaves (``head``, ``left_wrist``,
            ``left_foot``: an End Site, a fingertip, a toe) and joints whose SMPL-X children
            the source lacks (e.g. a source without toes: ``left_ankle``). None: that bone
            rests as SMPL-X's does (e.g. an upright head, a flat foot): no correction.
        floor: height of the floor along ``up`` in source units (None: unknown, 0 assumed).
    """

    names: tuple[str, ...]
    rest: np.ndarray
    rotations: np.ndarray
    positions: np.ndarray
    fps: float
    up: np.ndarray
    ends: Mapping[str, np.ndarray] = field(default_factory=dict)
    floor: float | None = None

    def index(self, name: str) -> int:
        return self.names.index(name)


#: SMPL-X leaf joints and the direction of their bone's end in the SMPL-X rest frame
#: (wrists: towards the middle finger's base, computed from the model).
_LEAF_DIRECTIONS = {"head": (0.0, 1.0, 0.0), "left_foot": (0.0, 0.0, 1.0), "right_foot": (0.0, 0.0, 1.0)}
_MIDDLE1 = {"left_wrist": sk.joint_index("left_middle1"), "right_wrist": sk.joint_index("right_middle1")}
#: Hinge joints and their flexion axis in the SMPL-X rest frame (positive angle = flexion).
HINGE_AXES = {"left_knee": (1.0, 0.0, 0.0), "right_knee": (1.0, 0.0, 0.0),
              "left_elbow": (0.0, -1.0, 0.0), "right_elbow": (0.0, 1.0, 0.0)}  # fmt: skip
_REQUIRED = ("pelvis", "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle")


class Retargeter:
    """Maps one source skeleton onto a body model; build once per skeleton, call per clip.

    Args:
        rest: ``(J, 3)`` source rest positions; names: source joint names; up: source up
            direction; ends: see :class:`SkeletonClip`; mapping: the :data:`JointMap`.
        body_model: the :class:`~ssomotion.body.model.BodyModel` to pose.
        hinges: SMPL-X hinge joint (knee, elbow) -> the source's flexion axis, a unit vector
            in the source's axes and the parent bone's frame (for a revolute joint: its
            axis, oriented so that flexion is a positive angle; see
            :func:`estimate_hinge_axis`). The corrections of the hinge and of its parent
            then also carry this axis onto :data:`HINGE_AXES`, which fixes the twist of the
            limb about its bone (a shortest-arc correction leaves it arbitrary).
        anchor: what the SMPL-X pelvis follows: ``hips`` (its hip centre on the source's
            hip centre; for sources whose root sits between the hips, e.g. DeepMimic) or
            ``root`` (the pelvis joint on the source's root joint; for sources whose root is
            the pelvis, e.g. CMU ``Hips``).
    """

    def __init__(self, names, rest, up, ends, mapping: JointMap, body_model, hinges: Mapping[str, np.ndarray] | None = None,
                 anchor: str = "hips"):  # fmt: skip
        if anchor not in ("hips", "root"):
            raise ValueRangeError(f"retarget: anchor must be hips or root, got {anchor!r}")
        self.anchor = anchor
        self.names = tuple(names)
        self.mapping = {n: mapping.get(n) for n in sk.BODY_JOINT_NAMES}
        missing = [n for n in _REQUIRED if self.mapping[n] is None]
        if missing:
            raise ValueRangeError(f"retarget: the joint map must drive {', '.join(missing)}")
        for src in self.mapping.values():
            for name in _source_names(src):
                if name not in self.names:
                    raise ValueRangeError(f"retarget: source joint {name!r} is not in the skeleton")
        self.body_model = body_model
        with torch.no_grad():
            self.J = body_model.rest_joints().double().cpu().numpy()  # (55, 3) SMPL-X rest frame
        rest = np.asarray(rest, dtype=np.float64)
        up = np.asarray(up, dtype=np.float64)
        up = up / np.linalg.norm(up)
        left = self._rest_of(rest, self.mapping["left_hip"]) - self._rest_of(rest, self.mapping["right_hip"])
        left = left - (left @ up) * up
        if np.linalg.norm(left) < 1e-9:
            raise ValueRangeError("retarget: the source hips do not span a left-right axis")
        left /= np.linalg.norm(left)
        self.A = np.stack([left, up, np.cross(left, up)])  # rows: source -> SMPL-X rest axes
        self.scale = _leg_length(lambda n: self.J[sk.joint_index(n)]) / _leg_length(lambda n: self._rest_of(rest, self.mapping[n]))
        self.P = {n: (None if s is None else self.scale * self.A @ self._rest_of(rest, s)) for n, s in self.mapping.items()}
        self.ends = {n: None if p is None else self.scale * self.A @ np.asarray(p, dtype=np.float64) for n, p in (ends or {}).items()}
        self.hinges = {n: self.A @ np.asarray(a, dtype=np.float64) for n, a in (hinges or {}).items() if a is not None}
        self.C: dict[str, np.ndarray] = {}
        for name in sk.BODY_JOINT_NAMES:  # parents first: a leaf may reuse its parent's
            if self.mapping[name] is not None:
                self.C[name] = self._correction(name)

    # ------------------------------------------------------------------ set-up
    def _rest_of(self, rest: np.ndarray, src: JointSource) -> np.ndarray:
        if isinstance(src, Blend):
            a, b = rest[self.names.index(src.a)], rest[self.names.index(src.b)]
            return (1.0 - src.weight) * a + src.weight * b
        return rest[self.names.index(src)]

    def _child_pairs(self, anchor: int, j: int, eps: float) -> list[tuple[str, np.ndarray, np.ndarray]]:
        """(child name, SMPL-X rest vector, source rest vector) from ``anchor`` to the first
        mapped descendants of ``j`` whose source position differs from the anchor's."""
        out = []
        for c in np.flatnonzero(sk.BODY_PARENTS == j):
            name = sk.BODY_JOINT_NAMES[c]
            pc = self.P[name]
            if pc is not None and np.linalg.norm(pc - self.P[sk.BODY_JOINT_NAMES[anchor]]) > eps:
                out.append((name, self.J[c] - self.J[anchor], pc - self.P[sk.BODY_JOINT_NAMES[anchor]]))
            else:
                out.extend(self._child_pairs(anchor, c, eps))
        return out

    def _correction(self, name: str) -> np.ndarray:
        j = sk.joint_index(name)
        pairs = self._child_pairs(j, j, eps=1e-3)
        hinge = name if name in self.hinges else next((h for h in self.hinges if sk.BODY_PARENTS[sk.joint_index(h)] == j), None)
        if hinge is not None and len(pairs) == 1:
            return rot.align_two(pairs[0][1], np.array(HINGE_AXES[hinge]), pairs[0][2], self.hinges[hinge])
        if not pairs:
            if name not in self.ends:
                parent = sk.BODY_PARENTS[j]
                return self.C.get(sk.BODY_JOINT_NAMES[parent], np.eye(3)) if parent >= 0 else np.eye(3)
            if self.ends[name] is None:  # the source bone rests as SMPL-X's does
                return np.eye(3)
            return rot.shortest_arc(self._end_direction(j), self.ends[name] - self.P[name])
        by_name = {n: (u, v) for n, u, v in pairs}
        lateral = [(n, "right_" + n[5:]) for n in by_name if n.startswith("left_") and "right_" + n[5:] in by_name]
        axial = [p for p in pairs if not p[0].startswith(("left_", "right_"))]
        if lateral and axial:
            (l, r), (_, u1, v1) = lateral[0], axial[0]
            return rot.align_two(u1, by_name[l][0] - by_name[r][0], v1, by_name[l][1] - by_name[r][1])
        if lateral:
            l, r = lateral[0]
            return rot.shortest_arc(by_name[l][0] - by_name[r][0], by_name[l][1] - by_name[r][1])
        return rot.shortest_arc(pairs[0][1], pairs[0][2])

    def _end_direction(self, j: int) -> np.ndarray:
        """SMPL-X rest direction of joint ``j``'s bone: to its first child, else (leaves) to
        the middle finger (wrists), straight up (head), or forward (feet)."""
        children = np.flatnonzero(sk.BODY_PARENTS == j)
        if len(children):
            return self.J[children[0]] - self.J[j]
        name = sk.BODY_JOINT_NAMES[j]
        return self.J[_MIDDLE1[name]] - self.J[j] if name in _MIDDLE1 else np.array(_LEAF_DIRECTIONS[name])

    # ------------------------------------------------------------------ per clip
    def source_hip_centre(self, clip: SkeletonClip) -> np.ndarray:
        """``(F, 3)`` the source hip centre in the Z-up world, scaled, floor at z = 0."""
        hips = [self._world_of(clip, self.mapping[n]) for n in ("left_hip", "right_hip")]
        return self._to_world(clip, 0.5 * (hips[0] + hips[1]))

    def _world_of(self, clip: SkeletonClip, src: JointSource) -> np.ndarray:
        if isinstance(src, Blend):
            return (1 - src.weight) * clip.positions[:, clip.index(src.a)] + src.weight * clip.positions[:, clip.index(src.b)]
        return clip.positions[:, clip.index(src)]

    def _to_world(self, clip: SkeletonClip, p: np.ndarray) -> np.ndarray:
        out = self.scale * (p @ self.A.T) @ W.T
        out[..., 2] -= self.scale * (clip.floor or 0.0)
        return out

    def global_rotations(self, clip: SkeletonClip) -> np.ndarray:
        """``(F, 22, 3, 3)`` SMPL-X world rotations in SMPL-X rest axes (before ``W``)."""
        gs = self.A @ clip.rotations @ self.A.T  # (F, J, 3, 3)
        out = np.empty((len(gs), sk.NUM_BODY_JOINTS, 3, 3))
        for j, name in enumerate(sk.BODY_JOINT_NAMES):
            src = self.mapping[name]
            if src is None:
                out[:, j] = out[:, sk.BODY_PARENTS[j]]
            elif isinstance(src, Blend):
                out[:, j] = rot.slerp(gs[:, clip.index(src.a)], gs[:, clip.index(src.b)], src.weight) @ self.C[name]
            else:
                out[:, j] = gs[:, clip.index(src)] @ self.C[name]
        return out

    def params(self, clip: SkeletonClip) -> np.ndarray:
        """``(F, 69) float64`` SMPL-X motion vectors at the clip's own frame rate (floor not
        yet fixed)."""
        g = self.global_rotations(clip)
        local = local_rotations(g, sk.BODY_PARENTS)
        local[:, 0] = W @ g[:, 0]
        j0 = self.J[0]
        if self.anchor == "root":
            pelvis = self._to_world(clip, self._world_of(clip, self.mapping["pelvis"]))
        else:
            hip_rest = 0.5 * (self.J[1] + self.J[2]) - j0
            pelvis = self.source_hip_centre(clip) - np.einsum("ij,fjk,k->fi", W, g[:, 0], hip_rest)
        aa = rot.to_rotvec(local).reshape(len(g), -1)
        return np.concatenate([aa, pelvis - j0], axis=1)

    def __call__(self, clip: SkeletonClip, actions: tuple[str, ...] = (), source: str = "", fps: float = TARGET_FPS,
                 floor: str = "constant") -> Motion:  # fmt: skip
        """The clip as a :class:`Motion` at ``fps``, soles on the floor: ``floor`` =
        ``constant`` (one vertical shift, :func:`floor_offset`), ``drift`` (a slowly varying
        shift, :func:`floor_drift`, for capture volumes whose floor is not level) or
        ``none``."""
        motion = Motion(self.params(clip), fps=clip.fps, actions=actions, source=source)
        if motion.fps != fps:
            motion = motion.resample(fps)
        if floor == "constant":
            motion = shift_up(motion, -floor_offset(motion, self.body_model))
        elif floor == "drift":
            motion = shift_up(motion, -floor_drift(motion, self.body_model))
        elif floor != "none":
            raise ValueRangeError(f"floor must be constant, drift or none, got {floor!r}")
        return motion


def _source_names(src: JointSource) -> tuple[str, ...]:
    if src is None:
        return ()
    if isinstance(src, Blend):
        return (src.a, src.b)
    return (src,)


def _leg_length(pos) -> float:
    """Mean hip-knee-ankle length of the two legs; ``pos(name)`` gives a joint's position."""
    total = 0.0
    for side in ("left", "right"):
        hip, knee, ankle = (pos(f"{side}_{n}") for n in ("hip", "knee", "ankle"))
        total += np.linalg.norm(knee - hip) + np.linalg.norm(ankle - knee)
    return total / 2


def floor_offset(motion: Motion, body_model, percentile: float = 25.0, upright: float = 0.6) -> float:
    """Height of the floor the clip stands on, metres: a low percentile, over the frames in
    which the body is upright (pelvis more than ``upright`` m above its lowest vertex; all
    frames when fewer than 5 are), of the lowest mesh vertex. Robust to a few frames of heel
    penetration or flight, and to lying or sitting on furniture above the floor."""
    low = motion.vertices(body_model)[..., 2].min(axis=1)
    pelvis = motion.joints(body_model)[:, 0, 2]
    keep = pelvis - low > upright
    return float(np.percentile(low[keep] if keep.sum() >= 5 else low, percentile))


def floor_drift(motion: Motion, body_model, window_s: float = 1.0) -> np.ndarray:
    """``(T,)`` slowly varying floor height: the per-frame lowest vertex, median-filtered over
    ``window_s`` seconds then smoothed over half that (keeps the gait's own bounce)."""
    from scipy.ndimage import median_filter, uniform_filter1d

    low = motion.vertices(body_model)[..., 2].min(axis=1).astype(np.float64)
    n = max(3, int(round(window_s * motion.fps)) | 1)
    return uniform_filter1d(median_filter(low, size=n, mode="nearest"), size=max(1, n // 2), mode="nearest")


def shift_up(motion: Motion, dz: float | np.ndarray) -> Motion:
    """The clip moved up by ``dz`` metres (a number or one per frame)."""
    params = motion.params.astype(np.float64).copy()
    params[:, 68] += dz
    return motion.replace(params=params)


def estimate_hinge_axis(parent_rot: np.ndarray, child_rot: np.ndarray, min_angle_deg: float = 20.0) -> np.ndarray | None:
    """The dominant rotation axis of a joint over a clip, in its parent's frame, or None if
    it never bends more than ``min_angle_deg``.

    parent_rot, child_rot: ``(F, 3, 3)`` world rotations of the parent bone and the joint.
    The axis is oriented along the bending (positive angles); frames are weighted by angle.
    """
    v = rot.to_rotvec(np.swapaxes(parent_rot, -1, -2) @ child_rot)
    angle = np.linalg.norm(v, axis=-1)
    big = angle > np.radians(min_angle_deg)
    if big.sum() < 3:
        return None
    axis = v[big].sum(0)
    return axis / np.linalg.norm(axis)
