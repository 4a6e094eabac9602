"""Forward kinematics of a generic joint tree (numpy, vectorised over frames)."""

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
