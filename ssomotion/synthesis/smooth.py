"""Spike-free pelvis path of a finished rollout (*ours*; not in the paper or its code).

The shipped model's rounds do not start where their history ends: the first new frame after
the standing start jumps 6-9 cm (pelvis 2.2-3.0 m/s in one frame, 66-90 m/s^2), and the
inertialised round boundaries (:func:`~ssomotion.synthesis.offsets.inertialise`) still
leave 30-70 m/s^2 over a few frames, where a person walking or sitting down stays under
15 (the training data's bound, ``scripts/pelvis_bounds.py``). This pass takes those spikes
out of the body's translation and leaves the rest of the path as it is:

* per axis, the translation ``x (T,)`` becomes the minimiser of the Whittaker smoother

  ``sum_t w_t (y_t - x_t)^2 + sum_k lam_k (y_(k-1) - 2 y_k + y_(k+1))^2``

  (a pentadiagonal positive-definite system, :func:`scipy.linalg.solveh_banded`), with
  ``w_t`` 1 except at the pinned frames (the first frame and each task's last: the start
  pose, where walks end and the sit / lie target), which keep their place;
* ``lam_k`` starts at :attr:`SmoothConfig.base` everywhere (a light smoothing that keeps
  a walk's 2 Hz bob: its gain there is over 0.9) and is multiplied by
  :attr:`SmoothConfig.grow` within :attr:`SmoothConfig.window` frames of every frame whose
  pelvis acceleration still exceeds :attr:`SmoothConfig.max_acc`, until none does or
  :attr:`SmoothConfig.rounds` are spent (at most to a hundredth of the pins' weight, so a
  pinned frame keeps its place): the smoothing is strong only where the spikes are.

Only the translation moves (SMPL-X turns the body about its pelvis, so the pelvis path is
the translation plus a constant): joint angles, and so the facing, stay as synthesised.
Run before the foot lock, which then plants the feet under the smoothed path.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ssomotion.conventions import MOTION_DIM, TRANSL
from ssomotion.errors import ValueRangeError


@dataclass(frozen=True)
class SmoothConfig:
    """Pelvis-path smoothing settings (ours).

    Attributes:
        max_acc: pelvis acceleration the pass smooths down to, m/s^2 (the gates allow 15).
        base: the second-difference weight everywhere (per frame^4; gain 0.9+ at 2 Hz, 30 fps).
        grow: factor on the weight near a frame still over ``max_acc``, per round.
        window: frames each side of such a frame whose weight grows.
        rounds: most reweighting rounds. 12 left a kink of 19.9 m/s^2 at the edge of the
            smoothed stretch of a round boundary (gate_81007, a sit from behind): the weight
            there grows only once the frame is over, a round later; 30 takes it out, and a
            round costs one banded solve.
        pin_weight: data weight of a pinned frame (1 elsewhere).
    """

    max_acc: float = 12.0
    base: float = 1.0
    grow: float = 4.0
    window: int = 4
    rounds: int = 30
    pin_weight: float = 1e6

    def __post_init__(self) -> None:
        if self.max_acc <= 0 or self.base <= 0 or self.grow <= 1 or self.window < 0 or self.rounds < 0:
            raise ValueRangeError(f"invalid SmoothConfig {self}: max_acc, base > 0, grow > 1, window, rounds >= 0")


def second_difference_acc(path: np.ndarray, fps: float) -> np.ndarray:
    """``(T-2,)`` acceleration magnitude of a path ``(T, 3)`` in m/s^2 (second differences)."""
    p = np.asarray(path, np.float64)
    return np.linalg.norm(p[2:] - 2 * p[1:-1] + p[:-2], axis=-1) * fps**2


def whittaker(x: np.ndarray, w: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """``(T, D)`` minimiser of ``sum_t w_t |y_t - x_t|^2 + sum_k lam_k |y_k-1 - 2 y_k + y_k+1|^2``
    for ``x (T, D)``, data weights ``w (T,) > 0`` and second-difference weights ``lam (T-2,)``
    (``lam[k]`` on the difference centred at frame ``k + 1``)."""
    x = np.asarray(x, np.float64)
    n = len(x)
    if n < 3:
        return x.copy()
    # A = diag(w) + D^T diag(lam) D, D the (n-2, n) second-difference operator: band of width 2
    diag = np.asarray(w, np.float64).copy()
    off1 = np.zeros(n - 1)
    off2 = np.zeros(n - 2)
    coef = np.array([1.0, -2.0, 1.0])
    for i in range(3):
        diag[i:n - 2 + i] += lam * coef[i] ** 2
    for i, j in ((0, 1), (1, 2)):
        off1[i:n - 2 + i] += lam * coef[i] * coef[j]
    off2 += lam * coef[0] * coef[2]
    from scipy.linalg import solveh_banded  # here: synthesize needs no scipy.linalg before its first round

    ab = np.zeros((3, n))  # upper form for solveh_banded
    ab[0, 2:] = off2
    ab[1, 1:] = off1
    ab[2] = diag
    return solveh_banded(ab, np.asarray(w, np.float64)[:, None] * x)


def smooth_path(params: np.ndarray, pinned: Sequence[int], fps: float, config: SmoothConfig = SmoothConfig()) -> np.ndarray:
    """``(T, 69)`` ``params`` with their translation (``[66:69]``) smoothed (module
    docstring); the frames ``pinned`` keep theirs."""
    p = np.asarray(params, np.float64)
    if p.ndim != 2 or p.shape[1] != MOTION_DIM:
        raise ValueRangeError(f"smooth_path expects (T, 69) parameters, got {p.shape}")
    n = len(p)
    if n < 3:
        return p.copy()
    x = p[:, TRANSL]
    w = np.ones(n)
    w[np.asarray(list(pinned), int)] = config.pin_weight
    lam = np.full(n - 2, config.base)
    y = whittaker(x, w, lam)
    for _ in range(config.rounds):
        over = np.flatnonzero(second_difference_acc(y, fps) > config.max_acc)
        if not len(over):
            break
        grow = np.zeros(n - 2, bool)
        for k in over:
            grow[max(k - config.window, 0):k + config.window + 1] = True
        lam[grow] = np.minimum(lam[grow] * config.grow, 1e-2 * config.pin_weight)  # the pins stay stronger
        y = whittaker(x, w, lam)
    out = p.copy()
    out[:, TRANSL] = y
    return out


def task_ends(tasks: Sequence[int]) -> list[int]:
    """Frames ``[0, last frame of each task ...]`` of a per-frame task index list."""
    t = np.asarray(tasks)
    ends = np.flatnonzero(t[1:] != t[:-1]).tolist() + [len(t) - 1]
    return sorted({0, *ends})


__all__ = ["SmoothConfig", "second_difference_acc", "whittaker", "smooth_path", "task_ends"]
