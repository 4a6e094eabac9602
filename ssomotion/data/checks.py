"""Physical sanity measures of a motion, on its joints (numpy; reusable by evaluation).

All functions take joint positions in the Z-up world, metres, with the floor at ``floor``
(default z = 0), at ``fps`` frames per second. Joint indices are the 22 SMPL-X body joints
(:data:`ssomotion.body.skeleton.BODY_JOINT_NAMES`).
"""

from __future__ import annotations

import numpy as np

from ssomotion.body.skeleton import BODY_JOINT_NAMES, FOOT_JOINTS
from ssomotion.conventions import FPS

#: Thresholds of the DIMOS contact score: speed in m/s, height in metres.
CONTACT_SPEED = 0.075
CONTACT_HEIGHT = 0.05
#: What a person does not do in any frame (the synthesis gates and the training clips'
#: checks share them): pelvis faster than SPEED_BOUND m/s, accelerating more than ACC_BOUND
#: m/s^2, the trunk leaning back more than LEAN_BOUND degrees while upright (training data:
#: walks 1.5, synthetic sits 5.9, ``scripts/pelvis_bounds.py``; 20 leaves room for a
#: reclined backrest).
SPEED_BOUND = 3.0
ACC_BOUND = 15.0
LEAN_BOUND = 20.0
#: m/s no foot joint (ankles, toe bases) exceeds in any frame: a swinging foot, not a foot
#: that jumps across the floor between two frames (40 synthetic walks peak at 5.4, median
#: 4.5; sits, stand-ups and lie-downs at 2.5). The synthesis gates read it.
FOOT_SPEED_BOUND = 7.0
#: Actions whose frames keep the trunk upright (a stand-up may start lying).
UPRIGHT_ACTIONS = ("walk", "sit")
#: Deepest a training clip's vertex may go under the floor, metres.
CLIP_FLOOR = 0.01


def _foot(joints: np.ndarray) -> np.ndarray:
    joints = np.asarray(joints, dtype=np.float64)
    if joints.ndim < 3 or joints.shape[-1] != 3 or joints.shape[-2] < 12:
        raise ValueError(f"joints must be (..., T, J >= 12, 3), got {joints.shape}")
    return joints[..., list(FOOT_JOINTS), :]


def foot_speed(joints: np.ndarray, fps: float = FPS) -> np.ndarray:
    """``(..., T-1, 4)`` speed (m/s) of the foot joints (ankles, feet: 7, 8, 10, 11) between
    consecutive frames of ``joints (..., T, J, 3)``."""
    f = _foot(joints)
    return np.linalg.norm(np.diff(f, axis=-3), axis=-1) * fps


def contact_score(joints: np.ndarray, fps: float = FPS, floor: float = 0.0, speed: float = CONTACT_SPEED,
                  height: float = CONTACT_HEIGHT) -> np.ndarray | float:
    """DIMOS foot-contact score of ``joints (..., T >= 3, J >= 12, 3)``, in (0, 1]: the mean
    over frames of ``exp(-max(min_f v_f(t) - speed, 0)) * exp(-max(|min_f z_f(t) - floor| -
    height, 0))`` over the foot joints f = left / right ankle and foot (SMPL-X 7, 8, 10, 11).

    The speed is the central difference ``|x(t+1) - x(t-1)| * fps / 2`` (m/s), so frames
    ``1 .. T-2`` count (``T - 2`` terms), each paired with the foot height of the same frame.
    ``speed`` m/s and ``height`` m are the official thresholds by default; ``floor`` m
    (official: 0, the absolute height is used). The one definition: the evaluation's
    locomotion metric (:func:`ssomotion.evaluation.metrics.locomotion_metrics`) and the
    data checks both use it. Returns a float for one motion, else an array ``(...)``.
    """
    f = _foot(joints)
    if f.shape[-3] < 3:
        raise ValueError(f"contact score needs at least 3 frames, got {f.shape[-3]}")
    v = np.linalg.norm(f[..., 2:, :, :] - f[..., :-2, :, :], axis=-1) * (fps / 2.0)  # (..., T-2, 4)
    low = np.abs(f[..., 1:-1, :, 2].min(axis=-1) - floor)  # (..., T-2)
    term = np.exp(-np.maximum(v.min(axis=-1) - speed, 0.0)) * np.exp(-np.maximum(low - height, 0.0))
    out = term.mean(axis=-1)
    return float(out) if out.ndim == 0 else out


def floor_penetration(points: np.ndarray, floor: float = 0.0) -> float:
    """Deepest point below the floor over all frames, metres (0 when nothing is below).

    points: ``(..., 3)`` joints or vertices."""
    z = np.asarray(points, dtype=np.float64)[..., 2]
    return float(max(0.0, floor - z.min()))


def sole_heights(joints: np.ndarray, rest_heights: np.ndarray, floor: float = 0.0) -> np.ndarray:
    """``(..., T, 2)`` estimated sole height above the floor of the left and right foot.

    Each foot's ankle and foot (toe-base) joint heights minus their heights above the sole in
    the standing rest pose (``rest_heights (4,)`` for joints 7, 8, 10, 11); the lower of the
    two per foot. 0 means the foot touches the floor.
    """
    f = _foot(joints)[..., 2] - np.asarray(rest_heights, dtype=np.float64) - floor  # (..., T, 4)
    return np.stack([np.minimum(f[..., 0], f[..., 2]), np.minimum(f[..., 1], f[..., 3])], axis=-1)


def stance_mask(joints: np.ndarray, fps: float = FPS, speed: float = 0.25) -> np.ndarray:
    """``(..., T, 2)`` whether the left / right foot is in stance: its slower foot joint
    (ankle or toe base) moves slower than ``speed`` m/s (velocities by central differences)."""
    f = _foot(joints)
    v = np.gradient(f, axis=-3) * fps
    s = np.linalg.norm(v, axis=-1)  # (..., T, 4)
    return np.stack([np.minimum(s[..., 0], s[..., 2]), np.minimum(s[..., 1], s[..., 3])], axis=-1) < speed


def foot_skating(joints: np.ndarray, fps: float = FPS, height: float = 0.05, rest_heights: np.ndarray | None = None) -> float:
    """Mean horizontal speed (m/s) of feet whose sole is within ``height`` of the floor, over
    foot-frames in contact. Needs ``rest_heights`` (see :func:`sole_heights`); without it the
    raw foot-joint heights are used."""
    f = _foot(joints)
    rest = np.zeros(4) if rest_heights is None else np.asarray(rest_heights, dtype=np.float64)
    h = f[..., 1:, :, 2] - rest
    v = np.linalg.norm(np.diff(f[..., :2], axis=-3), axis=-1) * fps
    m = h < height
    return float(v[m].mean()) if m.any() else 0.0


def pelvis_speed(pelvis: np.ndarray, fps: float) -> np.ndarray:
    """``(T-1,)`` m/s of a pelvis track ``(T, 3)`` (forward differences)."""
    p = np.asarray(pelvis, np.float64)
    return np.linalg.norm(np.diff(p, axis=0), axis=-1) * fps


def pelvis_acceleration(pelvis: np.ndarray, fps: float) -> np.ndarray:
    """``(T-2,)`` m/s^2 of a pelvis track ``(T, 3)`` (second differences)."""
    p = np.asarray(pelvis, np.float64)
    return np.linalg.norm(p[2:] - 2 * p[1:-1] + p[:-2], axis=-1) * fps**2


def lean_back(joints: np.ndarray) -> np.ndarray:
    """``(...,)`` degrees the trunk (pelvis -> neck) of joints ``(..., J, 3)`` leans back
    from the vertical, in the plane of the body's facing (negative: forward). A person
    sitting down leans forward (the synthetic sit clips up to 45 degrees) and sits upright or
    against a backrest; leaning far back on the way down is falling. The numpy face of
    :func:`ssomotion.body.posture.lean_back`, which the refinement's lean term uses."""
    import torch

    from ssomotion.body import posture

    return np.degrees(posture.lean_back(torch.as_tensor(np.asarray(joints, np.float64))).numpy())


def clip_faults(joints: np.ndarray, vertices: np.ndarray, body_pose: np.ndarray, actions, fps: float = FPS,
                floor: float = 0.0) -> list[str]:  # fmt: skip
    """Why a training clip is not training data: the whole-motion checks of the synthesis
    gates on every frame (pelvis speed and acceleration, the fastest foot joint, trunk leaning back in the frames of
    :data:`UPRIGHT_ACTIONS`, as the gates check walks and sits), no vertex more than :data:`CLIP_FLOOR` under the floor, every joint within
    :data:`JOINT_LIMITS_DEG`. Empty when it passes.

    joints ``(T, J, 3)``, vertices ``(T, V, 3)``, body_pose ``(T, 63)``, actions ``(T,)``
    names, metres in the Z-up world.
    """
    j = np.asarray(joints, dtype=np.float64)
    pelvis = j[:, 0]
    out = []
    if len(j) > 1 and (v := float(pelvis_speed(pelvis, fps).max())) > SPEED_BOUND:
        out.append(f"pelvis speed {v:.2f} m/s > {SPEED_BOUND:g}")
    if len(j) > 2 and (a := float(pelvis_acceleration(pelvis, fps).max())) > ACC_BOUND:
        out.append(f"pelvis acceleration {a:.1f} m/s^2 > {ACC_BOUND:g}")
    if len(j) > 1 and (f := float(foot_speed(j, fps).max())) > FOOT_SPEED_BOUND:
        out.append(f"a foot joint moves {f:.2f} m/s > {FOOT_SPEED_BOUND:g}")
    upright = np.array([a in UPRIGHT_ACTIONS for a in actions], dtype=bool)
    if upright.any() and (lean := float(lean_back(j[upright]).max())) > LEAN_BOUND:
        out.append(f"trunk leans back {lean:.1f} deg > {LEAN_BOUND:g}")
    if (depth := floor_penetration(vertices, floor)) > CLIP_FLOOR:
        out.append(f"a vertex {depth:.3f} m under the floor > {CLIP_FLOOR:g}")
    if limits := joint_limit_violations(body_pose):
        out.append("beyond joint limits: " + ", ".join(f"{k} {v:.0f} deg" for k, v in sorted(limits.items())))
    return out


#: Per side (left, right): the (ankle, toe-base) joints of a foot (SMPL-X 7 / 10, 8 / 11).
FOOT_SIDES: tuple[tuple[int, int], ...] = ((FOOT_JOINTS[0], FOOT_JOINTS[2]), (FOOT_JOINTS[1], FOOT_JOINTS[3]))


def flat_feet(joints: np.ndarray, flat: float = 0.02) -> np.ndarray:
    """``(T, 2) bool``: per frame of ``joints (T, J, 3)`` and foot (left, right), whether the
    foot stands flat: both its ankle and its toe-base joint are within ``flat`` (m) of their
    lowest height over the frames."""
    j = np.asarray(joints, dtype=np.float64)
    out = np.zeros((len(j), 2), bool)
    for side, (ankle, toe) in enumerate(FOOT_SIDES):
        za, zt = j[:, ankle, 2], j[:, toe, 2]
        out[:, side] = (za - za.min() < flat) & (zt - zt.min() < flat)
    return out


def foot_twist(joints: np.ndarray) -> np.ndarray:
    """``(..., 2)`` degrees between each foot (left, right: its ankle -> toe-base joint, in
    the plane) and the body's facing (:func:`ssomotion.body.posture.facing`), of joints
    ``(..., J, 3)``. A standing body's feet point 5-15 degrees out; a body turned over its
    planted feet has them up to 90 off."""
    import torch

    from ssomotion.body import posture

    j = np.asarray(joints, np.float64)
    ahead = posture.facing(torch.as_tensor(j)).numpy()
    out = []
    for ankle, toe in FOOT_SIDES:
        d = j[..., toe, :2] - j[..., ankle, :2]
        d = d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-9)
        out.append(np.degrees(np.arccos(np.clip((d * ahead).sum(-1), -1.0, 1.0))))
    return np.stack(out, -1)


def foot_slide(joints: np.ndarray, flat: float = 0.02) -> float:
    """The most either foot slides over the floor while it stands flat, metres: per foot, the
    horizontal path of its toe-base joint (SMPL-X 10 / 11) summed over consecutive frames in
    which it stands flat (:func:`flat_feet`) in ``joints (T, J, 3)``; the larger of the two
    feet. A foot that steps (lifts, moves, lands) or rolls over heel or toe adds nothing; a
    planted foot that glides adds its glide. Synthetic sits, stepping back to the seat
    included: under 0.01 m."""
    j = np.asarray(joints, dtype=np.float64)
    if len(j) < 2:
        return 0.0
    down = flat_feet(j, flat)
    out = 0.0
    for side, (_, toe) in enumerate(FOOT_SIDES):
        step = np.linalg.norm(np.diff(j[:, toe, :2], axis=0), axis=-1)
        out = max(out, float((step * (down[1:, side] & down[:-1, side])).sum()))
    return out


# ------------------------------------------------------------------ joint limits
#: Human ranges of motion (degrees) of the local SMPL-X joint rotations, per joint and
#: per axis of its own (rest) frame: x = left, y = up, z = front. ``sign`` +1 applies to
#: the left joint as written and the right joint mirrored (y, z ranges negated).
#: Knees and elbows are hinges: one direction of flexion, 0..150 degrees.
JOINT_LIMITS_DEG: dict[str, tuple[tuple[float, float], tuple[float, float], tuple[float, float]]] = {
    "hip": ((-140.0, 40.0), (-60.0, 60.0), (-50.0, 60.0)),
    "knee": ((-5.0, 150.0), (-20.0, 20.0), (-20.0, 20.0)),
    "ankle": ((-50.0, 60.0), (-35.0, 35.0), (-35.0, 35.0)),
    "foot": ((-60.0, 60.0), (-25.0, 25.0), (-25.0, 25.0)),
    "spine": ((-40.0, 60.0), (-45.0, 45.0), (-40.0, 40.0)),
    "neck": ((-60.0, 60.0), (-70.0, 70.0), (-50.0, 50.0)),
    "head": ((-60.0, 60.0), (-70.0, 70.0), (-50.0, 50.0)),
    "collar": ((-40.0, 40.0), (-40.0, 40.0), (-40.0, 40.0)),
    "shoulder": ((-180.0, 180.0), (-180.0, 180.0), (-180.0, 180.0)),
    "elbow": ((-20.0, 30.0), (-150.0, 5.0), (-20.0, 20.0)),
    "wrist": ((-90.0, 90.0), (-90.0, 90.0), (-90.0, 90.0)),
}  # fmt: skip


#: Euler order per joint kind: the joint's main axis first, so its range is not folded
#: (the middle Euler angle only spans +-90 degrees).
_EULER_ORDER = {"elbow": "YXZ", "shoulder": "ZYX"}


def _limit_key(name: str) -> str:
    base = name.removeprefix("left_").removeprefix("right_")
    return "spine" if base.startswith("spine") else base


def joint_limit_violations(body_pose: np.ndarray, tolerance_deg: float = 1.0) -> dict[str, float]:
    """Largest excess (degrees) over :data:`JOINT_LIMITS_DEG` per joint, for the joints that
    break a limit; an empty dict when every frame is within limits.

    body_pose: ``(..., 63)`` local axis-angle rotations of the 21 body joints (the middle of
    the 69-number motion vector). Each rotation is decomposed into the Euler angles of its
    own x, y, z axes (intrinsic, the joint's main axis first: ``YXZ`` for elbows, ``XYZ``
    otherwise); right-side joints are mirrored to the left first.
    """
    from scipy.spatial.transform import Rotation

    aa = np.asarray(body_pose, dtype=np.float64).reshape(-1, 21, 3)
    out: dict[str, float] = {}
    for j, name in enumerate(BODY_JOINT_NAMES[1:]):
        v = aa[:, j].copy()
        if name.startswith("right_"):
            v[:, 1:] *= -1.0  # mirror x -> -x: the rotation vector's y, z flip
        key = _limit_key(name)
        order = _EULER_ORDER.get(key, "XYZ")
        euler = np.degrees(Rotation.from_rotvec(v).as_euler(order))  # columns in ``order``
        ang = euler[:, [order.index(a) for a in "XYZ"]]  # columns x, y, z
        limits = np.array(JOINT_LIMITS_DEG[key])
        excess = np.maximum(limits[:, 0] - ang, ang - limits[:, 1]).max()
        if excess > tolerance_deg:
            out[name] = float(excess)
    return out
