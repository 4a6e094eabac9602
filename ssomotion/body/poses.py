"""Named body poses (rest, stand, sit, walk, lie) as 69-number motion vectors.

Joint rotations are in SMPL-X's local frames (the rest pose has every joint at identity,
x = the body's left, y = up, z = front): hip flexion is a negative rotation about x, knee
flexion positive about x, lowering the left arm from the T-pose negative about z. The global
orientation puts the body in the Z-up world facing +y (:func:`upright_orient`), or lying on
its back (head towards +y) for ``lie``: the identity orientation.
"""

from __future__ import annotations

import numpy as np
import torch

from ssomotion.body import skeleton as sk
from ssomotion.body.rotations import Y_UP_TO_Z_UP_FACING_Y, axis_angle_to_matrix, matrix_to_axis_angle, rotation_about_z
from ssomotion.conventions import TRANSL
from ssomotion.errors import ValueRangeError

POSE_NAMES = ("rest", "stand", "sit", "walk", "lie")


def _rot(axis: str, degrees: float) -> torch.Tensor:
    v = torch.zeros(3, dtype=torch.float64)
    v["xyz".index(axis)] = np.radians(degrees)
    return axis_angle_to_matrix(v)


def _compose(*rots: torch.Tensor) -> np.ndarray:
    """Axis-angle of ``rots[0] @ rots[1] @ ...`` (the last one applied first)."""
    r = torch.eye(3, dtype=torch.float64)
    for q in rots:
        r = r @ q
    return matrix_to_axis_angle(r).numpy()


def upright_orient(yaw: float = 0.0) -> np.ndarray:
    """Global orient (3,) of a body standing in the Z-up world, facing +y turned by ``yaw``
    radians about +z (counter-clockwise seen from above)."""
    return _compose(rotation_about_z(float(yaw), torch.float64), Y_UP_TO_Z_UP_FACING_Y.to(torch.float64))


def body_pose(name: str) -> np.ndarray:
    """(63,) local rotations of the 21 body joints for pose ``name``."""
    j = {n: np.zeros(3) for n in sk.BODY_JOINT_NAMES[1:]}
    arms_down = {"left_shoulder": _compose(_rot("z", -72)), "right_shoulder": _compose(_rot("z", 72))}
    if name == "rest":
        pass
    elif name == "stand":
        j.update(arms_down)
        j["left_elbow"], j["right_elbow"] = _compose(_rot("y", -10)), _compose(_rot("y", 10))
    elif name == "sit":
        for side in ("left", "right"):
            s = 1 if side == "left" else -1
            j[f"{side}_hip"] = _compose(_rot("x", -90), _rot("z", s * -4))
            j[f"{side}_knee"] = _compose(_rot("x", 90))
            j[f"{side}_shoulder"] = _compose(_rot("x", -25), _rot("z", s * -70))
            j[f"{side}_elbow"] = _compose(_rot("y", s * -55))
        j["spine1"] = _compose(_rot("x", 5))
    elif name == "walk":
        j["left_hip"], j["right_hip"] = _compose(_rot("x", -28)), _compose(_rot("x", 12))
        j["left_knee"], j["right_knee"] = _compose(_rot("x", 12)), _compose(_rot("x", 35))
        j["left_ankle"], j["right_ankle"] = _compose(_rot("x", 8)), _compose(_rot("x", 10))
        j["left_shoulder"] = _compose(_rot("x", 20), _rot("z", -75))
        j["right_shoulder"] = _compose(_rot("x", -22), _rot("z", 75))
        j["left_elbow"], j["right_elbow"] = _compose(_rot("y", -15)), _compose(_rot("y", 35))
    elif name == "lie":
        j.update(arms_down)
    else:
        raise ValueRangeError(f"unknown pose {name!r}; expected one of {', '.join(POSE_NAMES)}")
    return np.concatenate([j[n] for n in sk.BODY_JOINT_NAMES[1:]]).astype(np.float32)


def named_pose(name: str, body_model=None) -> np.ndarray:
    """(69,) motion vector of pose ``name`` in the Z-up world: pelvis above the origin,
    lowest vertex on the floor z = 0 (needs ``body_model``; without it transl is zero)."""
    if name == "lie":
        # Identity: SMPL-X's up (+y) lies along world +y (head towards +y), its front (+z)
        # points up: lying on the back.
        orient = np.zeros(3)
    else:
        orient = upright_orient()
    params = np.concatenate([orient, body_pose(name), np.zeros(3)]).astype(np.float32)
    return params if body_model is None else place_on_floor(body_model, params)


def place_on_floor(body_model, params: np.ndarray) -> np.ndarray:
    """Set the translation of one frame (69,) so that the pelvis is above the world origin
    and the lowest vertex touches z = 0."""
    params = np.array(params, dtype=np.float32)
    with torch.no_grad():
        out = body_model(torch.as_tensor(params)[None])
    pelvis = out.joints[0, 0].numpy()
    low = out.vertices[0, :, 2].min().item()
    params[TRANSL] -= np.array([pelvis[0], pelvis[1], low], dtype=np.float32)
    return params
