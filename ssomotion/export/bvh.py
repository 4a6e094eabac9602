"""BVH (Biovision hierarchy) export of a motion: the 22-joint SMPL-X body skeleton.

The file:

* **Skeleton**: the 22 body joints of :mod:`ssomotion.body.skeleton` (``pelvis`` ..
  ``right_wrist``, SMPL-X's names and tree), written depth first. ``OFFSET``\\ s are the body
  model's rest joints (:meth:`~ssomotion.body.model.BodyModel.rest_joints`, the clip's betas)
  relative to their parents. The root's ``OFFSET`` is ``0 0 0``, so its position channels
  are the pelvis's world position whichever way a reader combines the two. The leaves
  (head, feet, wrists) end in an ``End Site`` at half their own offset beyond them (it only
  sets a bone length in Blender).
* **Rest pose** (every channel zero): the model's rest pose, upright, pelvis at the origin,
  facing the project world's +y (in a Z-up file +y, in a Y-up file -z).
* **Channels**: the root has ``Xposition Yposition Zposition Zrotation Yrotation
  Xrotation``, every other joint ``Zrotation Yrotation Xrotation``. Rotations are Euler
  angles in degrees, **ZYX intrinsic**: ``R = Rz(a) @ Ry(b) @ Rx(c)`` for the listed values
  ``a b c``, acting on column vectors; a joint's world rotation is its parent's times its
  own, its world position its parent's plus the parent's world rotation applied to its
  ``OFFSET``. Each angle is unwrapped over time (no 360-degree jumps between frames).
* **Units**: metres (import into Blender at scale 1.0; for a tool that expects
  centimetres, scale by 100).
* **Up axis**: ``up="z"`` (the default) writes the project's Z-up world as it is;
  ``up="y"`` rotates it to Y up, ``(x, y, z) -> (x, z, -y)``, which Blender's default BVH
  importer (forward -Z, up Y) turns back into the project's coordinates.
* ``Frame Time`` is ``1 / fps`` of the clip.

Forward kinematics of the file gives :meth:`~ssomotion.body.motion.Motion.joints` (the
Y-up file: rotated by :data:`UP_ROTATIONS` ``["y"]``), to the printed precision
(:data:`DECIMALS` decimals: micrometres, micro-degrees).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import roma
import torch

from ssomotion.body import skeleton as sk
from ssomotion.body.rotations import Y_UP_TO_Z_UP_FACING_Y
from ssomotion.errors import ValueRangeError
from ssomotion.io import save_text

#: World rotation from the project's Z-up world to the file's axes, per ``up``.
UP_ROTATIONS = {
    "z": np.eye(3),
    "y": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]),
}
#: Euler order of the rotation channels (intrinsic, the order they are listed in).
EULER_ORDER = "ZYX"
ROOT_CHANNELS = ("Xposition", "Yposition", "Zposition") + tuple(f"{a}rotation" for a in EULER_ORDER)
JOINT_CHANNELS = tuple(f"{a}rotation" for a in EULER_ORDER)
#: End Site offset of a leaf joint, as a fraction of the leaf's own offset.
END_SITE_FRACTION = 0.5
DECIMALS = 6


def depth_first_order(parents: np.ndarray) -> list[int]:
    """Joint indices in BVH (depth-first, children by index) order."""
    children: dict[int, list[int]] = {j: [] for j in range(len(parents))}
    for j, p in enumerate(parents):
        if p >= 0:
            children[int(p)].append(j)
    order, stack = [], [0]
    while stack:
        j = stack.pop()
        order.append(j)
        stack.extend(reversed(children[j]))
    return order


def bvh_channels(motion, body_model, up: str = "z") -> tuple[np.ndarray, np.ndarray]:
    """Offsets and frame values of ``motion`` in the file's axes, in SMPL-X joint order.

    Returns ``offsets (22, 3)`` metres (the root's: zeros) and ``values (T, 22, 6)``: per
    joint the position (metres; only the root's is written) then the
    :data:`EULER_ORDER` angles (degrees, unwrapped over time).

    With ``W`` = :data:`UP_ROTATIONS` ``[up]`` and ``Q = W @ Y_UP_TO_Z_UP_FACING_Y`` (SMPL-X's
    rest frame -> the file's upright, facing-+y pose): offsets are ``Q (J_j - J_parent)``, a
    joint's rotation ``Q R_j Q^T``, the root's ``W R_0 Q^T`` at ``W (J_0 + transl)``. Then
    the file's world rotations are ``W G_j Q^T`` and its joints ``W x_j``: the motion's
    joints in the file's axes.
    """
    if up not in UP_ROTATIONS:
        raise ValueRangeError(f"up axis must be one of {', '.join(UP_ROTATIONS)}, got {up!r}")
    w = torch.as_tensor(UP_ROTATIONS[up], dtype=torch.float64)
    q = w @ Y_UP_TO_Z_UP_FACING_Y.to(torch.float64)
    betas = None if motion.betas is None else torch.from_numpy(np.array(motion.betas, np.float32))[None]
    with torch.no_grad():
        rest = body_model.rest_joints(betas).reshape(-1, 3)[: sk.NUM_BODY_JOINTS].double().cpu()
    parents = sk.BODY_PARENTS
    offsets = torch.zeros_like(rest)
    offsets[1:] = (rest[1:] - rest[parents[1:]]) @ q.T
    rot = torch.as_tensor(motion.rotation_matrices(), dtype=torch.float64)  # (T, 22, 3, 3)
    local = q @ rot @ q.T
    local[:, 0] = w @ rot[:, 0] @ q.T
    angles = roma.rotmat_to_euler(EULER_ORDER, local, degrees=True).numpy()
    angles = np.unwrap(angles, axis=0, period=360.0)
    root = (rest[0] + torch.from_numpy(np.array(motion.transl, dtype=np.float64))) @ w.T
    values = np.zeros((len(motion), sk.NUM_BODY_JOINTS, 6))
    values[:, 0, :3] = root.numpy()
    values[:, :, 3:] = angles
    return offsets.numpy(), values


def bvh_text(motion, body_model, up: str = "z") -> str:
    """The BVH file of ``motion`` (a :class:`~ssomotion.body.motion.Motion`) as text."""
    offsets, values = bvh_channels(motion, body_model, up)
    parents = sk.BODY_PARENTS
    names = sk.BODY_JOINT_NAMES
    order = depth_first_order(parents)
    has_child = set(int(p) for p in parents[1:])
    fmt = f"{{:.{DECIMALS}f}}"

    def vec(v) -> str:
        return " ".join(fmt.format(x) for x in np.round(v, DECIMALS) + 0.0)  # + 0.0: no "-0.000000"

    lines = ["HIERARCHY"]
    depth_of = {0: 0}
    open_depth = 0  # blocks currently open
    for j in order:
        d = depth_of[j]
        while open_depth > d:  # close the blocks of finished subtrees
            open_depth -= 1
            lines.append("\t" * open_depth + "}")
        tab = "\t" * d
        chans = ROOT_CHANNELS if j == 0 else JOINT_CHANNELS
        lines += [f"{tab}{'ROOT' if j == 0 else 'JOINT'} {names[j]}", f"{tab}{{",
                  f"{tab}\tOFFSET {vec(offsets[j])}", f"{tab}\tCHANNELS {len(chans)} {' '.join(chans)}"]  # fmt: skip
        open_depth = d + 1
        if j not in has_child:
            lines += [f"{tab}\tEnd Site", f"{tab}\t{{", f"{tab}\t\tOFFSET {vec(END_SITE_FRACTION * offsets[j])}", f"{tab}\t}}"]
        for c in range(len(parents)):
            if parents[c] == j:
                depth_of[c] = d + 1
    while open_depth > 0:
        open_depth -= 1
        lines.append("\t" * open_depth + "}")
    lines += ["MOTION", f"Frames: {len(motion)}", f"Frame Time: {1.0 / motion.fps:.8f}"]
    columns = [values[:, 0, :]] + [values[:, j, 3:] for j in order[1:]]
    frames = np.concatenate(columns, axis=1)
    lines += [vec(row) for row in frames]
    return "\n".join(lines) + "\n"


def write_bvh(motion, path: str | Path, body_model, up: str = "z") -> Path:
    """Write ``motion`` as BVH at ``path`` (atomic)."""
    return save_text(path, bvh_text(motion, body_model, up))
