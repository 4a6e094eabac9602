"""The joint-hint masking of training (official ``random_mask_train`` + the two cases).

Per sample: one random joint (of the 22) is hinted on a random subset of 1 .. T-1 frames;
then with probability 1/3 the first frame's full body is hinted too, with probability 1/3
the first 5 frames' full bodies (history), and with probability 1/3 nothing more.
"""

from __future__ import annotations

import torch
from torch import Tensor

from ssomotion.conventions import HISTORY_FRAMES  # noqa: E402,F401 - full-body history frames of the third case


def random_joint_hint(joints: Tensor, generator: torch.Generator | None = None) -> tuple[Tensor, Tensor]:
    """Mask ``joints (B, T, J, 3)`` for training.

    Returns:
        hint ``(B, T, J, 3)`` (zero where not hinted) and mask ``(B, T, J) bool``.
    """
    b, t, j, _ = joints.shape
    dev = joints.device
    rand = lambda *s: torch.rand(*s, generator=generator).to(dev)  # noqa: E731
    randint = lambda hi, *s: torch.randint(0, hi, s, generator=generator).to(dev)  # noqa: E731
    joint = randint(j, b)  # (B,)
    count = 1 + randint(t - 1, b)  # (B,) in [1, T-1]
    rank = rand(b, t).argsort(dim=1).argsort(dim=1)  # a random permutation's ranks
    frames = rank < count[:, None]  # (B, T): `count` random frames
    mask = torch.zeros(b, t, j, dtype=torch.bool, device=dev)
    mask[torch.arange(b, device=dev)[:, None], torch.arange(t, device=dev)[None], joint[:, None]] = frames
    case = randint(3, b)
    mask[:, :1] |= (case == 1)[:, None, None]
    mask[:, :HISTORY_FRAMES] |= (case == 2)[:, None, None]
    return joints * mask[..., None], mask
