"""Posing the body from world-space goals: body facts, two-bone leg IK, and world (global)
joint rotations -> the 69-number motion vector. Numpy, float64, vectorised over frames.

Rotations here are **world rotations in SMPL-X terms**: ``G[j]`` maps SMPL-X rest-frame
vectors (x = the body's left, y = up, z = front) to the Z-up world, so an upright body
facing world +y has ``G = W`` (:data:`ssomotion.data.retarget.W`) at every joint. Body-local
turns are right-multiplied: ``G @ rot_axis("x", a)`` turns about the joint's own left axis
(+x: lean forward for the trunk, flex for the knee, toes down for the foot).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ssomotion.body import skeleton as sk
from ssomotion.body.motion import Motion
from ssomotion.body.poses import named_pose
from ssomotion.conventions import FPS, MOTION_DIM
from ssomotion.data import rotations as rot
from ssomotion.data.kinematics import local_rotations
from ssomotion.data.retarget import W

#: Joint indices of the 22 body joints by name.
J = {n: i for i, n in enumerate(sk.BODY_JOINT_NAMES)}
PARENTS = sk.BODY_PARENTS
SIDES = ("left", "right")


def upright(yaw: np.ndarray | float) -> np.ndarray:
    """``(..., 3, 3)`` the world rotation of an upright body part facing ``yaw`` (radians,
    0 = world +y, counter-clockwise)."""
    return rot.rot_z(yaw) @ W


def forward_xy(yaw: np.ndarray | float) -> np.ndarray:
    """``(..., 2)`` the horizontal unit vector a body with heading ``yaw`` faces."""
    yaw = np.asarray(yaw, dtype=np.float64)
    return np.stack([-np.sin(yaw), np.cos(yaw)], axis=-1)


def right_xy(yaw: np.ndarray | float) -> np.ndarray:
    """``(..., 2)`` the horizontal unit vector to the right of heading ``yaw``."""
    yaw = np.asarray(yaw, dtype=np.float64)
    return np.stack([np.cos(yaw), np.sin(yaw)], axis=-1)


@dataclass(frozen=True)
class BodyGeometry:
    """Facts of one body model needed to pose it, all in metres, SMPL-X rest frame.

    Attributes:
        joints: ``(55, 3)`` rest joints.
        sole: height (rest y) of the soles.
        ankle_height / foot_height: ankle / toe-base joint above the sole.
        pelvis_height: standing pelvis above the soles.
        heel, ball, toe: ``(3,)`` heel and toe-tip points on the sole and the toe-base joint,
            relative to the ankle joint (rest frame).
        sit_offset: pelvis above the seat surface in a seated pose.
        lie_offset: pelvis above the lying surface for a body lying on its back.
        leg_reach: longest hip-to-ankle distance (straight knee).
    """

    joints: np.ndarray
    sole: float
    ankle_height: float
    foot_height: float
    pelvis_height: float
    heel: np.ndarray
    ball: np.ndarray
    toe: np.ndarray
    sit_offset: float
    lie_offset: float
    leg_reach: float

    @classmethod
    def of(cls, body_model) -> "BodyGeometry":
        with torch.no_grad():
            rest = body_model(torch.zeros(1, MOTION_DIM, dtype=body_model.dtype), extra_joints=True)
        v = rest.vertices[0].double().cpu().numpy()
        j = rest.joints[0].double().cpu().numpy()
        extra = rest.extra_joints[0].double().cpu().numpy()
        sole = float(v[:, 1].min())
        ankle, foot = j[J["left_ankle"]], j[J["left_foot"]]
        heel = extra[sk.EXTRA_JOINT_NAMES.index("left_heel")].copy()
        toe = extra[sk.EXTRA_JOINT_NAMES.index("left_big_toe")].copy()
        heel[1] = toe[1] = sole
        a, b = j[J["left_knee"]] - j[J["left_hip"]], ankle - j[J["left_knee"]]

        def low_below_pelvis(name: str, near: float | None = None) -> float:
            with torch.no_grad():
                out = body_model(torch.as_tensor(named_pose(name), dtype=body_model.dtype)[None])
            vv, jj = out.vertices[0].double().cpu().numpy(), out.joints[0].double().cpu().numpy()
            sel = np.abs(vv[:, 1] - jj[0, 1]) < near if near else slice(None)
            return float(jj[0, 2] - vv[sel, 2].min())

        return cls(
            joints=j, sole=sole, ankle_height=float(ankle[1] - sole), foot_height=float(foot[1] - sole),
            pelvis_height=float(j[0, 1] - sole), heel=heel - ankle, ball=foot - ankle, toe=toe - ankle,
            sit_offset=low_below_pelvis("sit", near=0.12), lie_offset=low_below_pelvis("lie"),
            leg_reach=float(np.linalg.norm(a + b)),
        )  # fmt: skip

    def rest_foot_heights(self) -> np.ndarray:
        """``(4,)`` rest heights above the sole of joints 7, 8, 10, 11 (for
        :func:`ssomotion.data.checks.sole_heights`)."""
        return self.joints[[7, 8, 10, 11], 1] - self.sole


def knee_angle(a: np.ndarray, b: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Knee flexion (radians, about the thigh's x axis) that makes the hip-to-ankle distance
    ``d (...)`` for rest thigh vector ``a`` and shin vector ``b`` (3,): solves
    ``|a + Rx(t) b| = d`` on the bending branch; distances out of reach are clamped."""
    p = a[1] * b[1] + a[2] * b[2]
    q = a[2] * b[1] - a[1] * b[2]
    k = (np.asarray(d) ** 2 - a @ a - b @ b) / 2.0 - a[0] * b[0]
    rho = np.hypot(p, q)
    return np.arctan2(q, p) + np.arccos(np.clip(k / rho, -1.0, 1.0))


def leg_ik(geom: BodyGeometry, side: str, hip: np.ndarray, ankle: np.ndarray, knee_dir: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World rotations ``(T, 3, 3)`` of the thigh (hip joint) and shin (knee joint) putting
    the ankle joint at ``ankle (T, 3)`` from the hip joint at ``hip (T, 3)``, the knee bending
    towards ``knee_dir (T, 3)`` (world; the thigh's front axis is turned as close to it as
    the leg allows). Out-of-reach targets give a straight leg pointing at them."""
    jh, jk, ja = (geom.joints[J[f"{side}_{n}"]] for n in ("hip", "knee", "ankle"))
    a, b = jk - jh, ja - jk
    target = ankle - hip
    theta = knee_angle(a, b, np.linalg.norm(target, axis=-1))
    shin = rot.rot_axis("x", theta)
    leg = a + np.einsum("tij,j->ti", shin, b)  # (T, 3) hip -> ankle, thigh frame
    thigh = rot.align_two(leg, np.broadcast_to([0.0, 0.0, 1.0], leg.shape), target, knee_dir)
    return thigh, thigh @ shin


def params_from_globals(geom: BodyGeometry, g: np.ndarray, pelvis: np.ndarray) -> np.ndarray:
    """``(T, 69)`` motion vectors from world rotations ``g (T, 22, 3, 3)`` and world pelvis
    positions ``(T, 3)``."""
    aa = rot.to_rotvec(local_rotations(g, PARENTS)).reshape(len(g), -1)
    return np.concatenate([aa, pelvis - geom.joints[0]], axis=1)


def chain_globals(g0: np.ndarray, local: dict[str, np.ndarray], fixed: dict[str, np.ndarray]) -> np.ndarray:
    """``(T, 22, 3, 3)`` world rotations: the pelvis ``g0 (T, 3, 3)``; joints in ``fixed``
    take the given world rotation, the others their parent's times ``local[name]`` (identity
    when absent)."""
    t = len(g0)
    g = np.empty((t, sk.NUM_BODY_JOINTS, 3, 3))
    g[:, 0] = g0
    for j in range(1, sk.NUM_BODY_JOINTS):
        name = sk.BODY_JOINT_NAMES[j]
        if name in fixed:
            g[:, j] = fixed[name]
        elif name in local:
            g[:, j] = g[:, PARENTS[j]] @ local[name]
        else:
            g[:, j] = g[:, PARENTS[j]]
    return g


def hip_positions(geom: BodyGeometry, g0: np.ndarray, pelvis: np.ndarray) -> dict[str, np.ndarray]:
    """World positions ``(T, 3)`` of the two hip joints from the pelvis rotation and position."""
    rest = geom.joints
    return {s: pelvis + np.einsum("tij,j->ti", g0, rest[J[f"{s}_hip"]] - rest[0]) for s in SIDES}


def motion_from_globals(geom: BodyGeometry, g: np.ndarray, pelvis: np.ndarray, action: str, source: str, fps: float = FPS) -> Motion:
    """A :class:`Motion` labelled ``action`` on every frame."""
    params = params_from_globals(geom, g, pelvis)
    return Motion(params, fps=fps, actions=(action,) * len(params), source=source)


def smooth_step(x: np.ndarray) -> np.ndarray:
    """Minimum-jerk ease ``10x^3 - 15x^4 + 6x^5`` of ``x`` clipped to [0, 1]."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * x * (10.0 + x * (-15.0 + 6.0 * x))


def ramp(t: np.ndarray, t0: float, t1: float) -> np.ndarray:
    """Minimum-jerk 0 -> 1 between times ``t0`` and ``t1``."""
    return smooth_step((np.asarray(t) - t0) / max(t1 - t0, 1e-9))
