"""The pelvis-path smoothing of finished rollouts (:mod:`ssomotion.synthesis.smooth`)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from ssomotion.synthesis.smooth import SmoothConfig, second_difference_acc, smooth_path, task_ends, whittaker

FPS = 30.0


def _walk(n: int = 120, jump_at: tuple[int, ...] = (), jump: float = 0.08) -> np.ndarray:
    """``(n, 69)``: a 1.2 m/s walk along x with a 2 cm, 2 Hz vertical bob, the path moved
    ``jump`` m forward from each frame of ``jump_at`` on (a round that starts ahead of its
    history), joint angles random but fixed per frame."""
    t = np.arange(n) / FPS
    p = np.random.default_rng(0).normal(0, 0.3, (n, 69))
    p[:, 66] = 1.2 * t + sum(jump * (np.arange(n) >= k) for k in jump_at)
    p[:, 67] = 0.3
    p[:, 68] = 0.93 + 0.02 * np.sin(2 * np.pi * 2.0 * t)
    return p


@settings(max_examples=25, deadline=None)
@given(st.integers(3, 40), st.integers(0, 10_000))
def test_whittaker_solves_its_normal_equations(n, seed):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, 3))
    w = rng.uniform(0.5, 2.0, n)
    lam = rng.uniform(0.0, 50.0, n - 2)
    d = np.zeros((n - 2, n))
    for k in range(n - 2):
        d[k, k:k + 3] = (1.0, -2.0, 1.0)
    dense = np.linalg.solve(np.diag(w) + d.T @ np.diag(lam) @ d, w[:, None] * x)
    np.testing.assert_allclose(whittaker(x, w, lam), dense, atol=1e-9)


def test_a_jump_is_smoothed_below_the_bound_and_the_rest_kept():
    p = _walk(jump_at=(5, 30, 55))
    assert second_difference_acc(p[:, 66:], FPS).max() > 60  # 8 cm in one frame: 72 m/s^2
    cfg = SmoothConfig()
    out = smooth_path(p, [0, len(p) - 1], FPS, cfg)
    assert second_difference_acc(out[:, 66:], FPS).max() <= cfg.max_acc + 1e-9
    np.testing.assert_array_equal(out[:, :66], p[:, :66])  # joint angles (and the facing) untouched
    np.testing.assert_allclose(out[[0, -1], 66:], p[[0, -1], 66:], atol=1e-4)  # pinned frames stay
    # the jumps are spread over a few frames, not over the walk: far from them the path is kept
    far = np.r_[80:110]
    assert np.abs(out[far, 66:] - p[far, 66:]).max() < 0.01


def test_a_smooth_walk_is_left_as_it_is():
    p = _walk()
    out = smooth_path(p, [0, len(p) - 1], FPS)
    assert np.abs(out[:, 66:] - p[:, 66:]).max() < 0.003  # the bob survives the light base smoothing
    bob = out[20:100, 68] - out[20:100, 68].mean()
    assert bob.std() > 0.9 * (p[20:100, 68] - p[20:100, 68].mean()).std()


def test_pinned_frames_keep_their_place_under_strong_smoothing():
    p = _walk(jump_at=(40,), jump=0.3)
    pins = [0, 39, 60, len(p) - 1]
    out = smooth_path(p, pins, FPS, SmoothConfig(max_acc=1.0, rounds=20))
    np.testing.assert_allclose(out[pins, 66:], p[pins, 66:], atol=1e-3)


def test_task_ends():
    assert task_ends([0, 0, 0, 1, 1, 2]) == [0, 2, 4, 5]
    assert task_ends([0]) == [0]


def test_a_real_rollouts_boundaries_are_smoothed_without_a_kink_at_the_edge():
    """The translation of a shipped-model rollout before smoothing (gate room 81007, a sit from
    behind; round boundaries at 55-60 m/s^2, sit frames up to 211): with 12 reweighting
    rounds the edge of a boundary's smoothed stretch kept a 19.9 m/s^2 kink; the default
    takes every frame under the bound."""
    from pathlib import Path

    data = np.load(Path(__file__).parent / "data" / "path_kink_81007.npz")
    p = np.zeros((len(data["transl"]), 69))
    p[:, 66:] = data["transl"]
    assert second_difference_acc(p[:, 66:], FPS).max() > 200
    cfg = SmoothConfig()
    out = smooth_path(p, data["pins"], FPS, cfg)
    assert second_difference_acc(out[:, 66:], FPS).max() <= cfg.max_acc + 1e-6
    short = smooth_path(p, data["pins"], FPS, SmoothConfig(rounds=12))
    assert second_difference_acc(short[:, 66:], FPS).max() > 15  # the kink the default takes out
    np.testing.assert_allclose(out[data["pins"], 66:], p[data["pins"], 66:], atol=1e-4)
