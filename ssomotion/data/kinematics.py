"""Forward kinematics of a generic joint tree and its inverse for rotations (numpy,
vectorised over frames). The torch face, for the SMPL-X body, is
:func:`ssomotion.body.model.forward_kinematics`."""

from __future__ import annotations

import numpy as np


def chain_fk(local_rot: np.ndarray, local_trans: np.ndarray, parents: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World rotations ``(F, J, 3, 3)`` and positions ``(F, J, 3)`` of a tree.

    local_rot: ``(F, J, 3, 3)`` each joint's rotation relative to its parent;
    local_trans: ``(F, J, 3)`` each joint's position in its parent's frame (for the root: in
    the world); parents: ``(J,)`` with ``parents[j] < j`` and -1 for the root.
    """
    rots, pos = np.empty_like(local_rot), np.empty_like(local_trans)
    for j, p in enumerate(parents):
        if p < 0:
            rots[:, j], pos[:, j] = local_rot[:, j], local_trans[:, j]
        else:
            rots[:, j] = rots[:, p] @ local_rot[:, j]
            pos[:, j] = pos[:, p] + np.einsum("fij,fj->fi", rots[:, p], local_trans[:, j])
    return rots, pos


def local_rotations(world_rot: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """``(F, J, 3, 3)`` each joint's rotation relative to its parent, from world rotations
    ``(F, J, 3, 3)`` of a tree with ``parents (J,)`` (-1 or any value for the root, whose
    rotation is kept): the inverse of :func:`chain_fk`'s rotations."""
    parents = np.asarray(parents)
    local = np.empty_like(world_rot)
    local[:, 0] = world_rot[:, 0]
    local[:, 1:] = np.swapaxes(world_rot[:, parents[1:]], -1, -2) @ world_rot[:, 1:]
    return local
