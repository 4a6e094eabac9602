"""The foot-spike repair (``synthesis.despike``): a leg thrown out for a frame is rebuilt
from its neighbours, a jump is spread until the feet keep under the bound, and a motion
without spikes -- a synthetic walk swinging its feet at walking pace -- is left bit for bit."""

import numpy as np
import pytest

from ssomotion.body.model import default_body_model
from ssomotion.data.checks import FOOT_SPEED_BOUND, foot_speed
from ssomotion.data.posing import BodyGeometry
from ssomotion.data.synthetic import walk
from ssomotion.synthesis.despike import DespikeConfig, despike


@pytest.fixture(scope="module")
def body():
    return default_body_model()


@pytest.fixture(scope="module")
def a_walk(body):
    return walk(np.random.default_rng(3), BodyGeometry.of(body)).params.astype(np.float64)


def _fastest(body, params):
    import torch
    with torch.no_grad():
        j = body.joints(torch.as_tensor(np.asarray(params, np.float32))).numpy()
    return foot_speed(j).max(-1)  # (T-1,) m/s


def test_a_walk_without_spikes_is_kept_bit_for_bit(body, a_walk):
    assert _fastest(body, a_walk).max() < DespikeConfig().max_foot_speed
    assert np.array_equal(despike(body, a_walk), a_walk)


def test_a_leg_thrown_out_for_one_frame_is_rebuilt_from_its_neighbours(body, a_walk):
    bad = a_walk.copy()
    k = len(bad) // 2
    bad[k, 3] -= np.radians(60.0)  # left hip flexed in one frame: the foot kicks forward and back
    assert _fastest(body, bad).max() > FOOT_SPEED_BOUND
    fixed = despike(body, bad)
    assert _fastest(body, fixed).max() <= DespikeConfig().max_foot_speed
    changed = np.flatnonzero(np.abs(fixed - bad).max(1) > 0)
    assert changed.tolist() == [k]  # only the thrown frame, not its neighbours
    assert np.abs(fixed[k] - a_walk[k]).max() < 0.05  # back near where the walk had it


def test_a_jump_is_spread_over_frames_and_fixed_frames_stay(body, a_walk):
    bad = a_walk.copy()
    k = len(bad) // 2
    bad[k:, 66] += 0.5  # the whole body jumps 0.5 m sideways between frames k-1 and k (15 m/s)
    assert _fastest(body, bad).max() > 14
    fixed = despike(body, bad)
    assert _fastest(body, fixed).max() <= DespikeConfig().max_foot_speed
    changed = np.flatnonzero(np.abs(fixed - bad).max(1) > 0)
    assert 2 <= len(changed) <= DespikeConfig().max_frames and abs(changed.mean() - k) < 3
    # with the frames around the jump fixed, nothing can be rebuilt there
    keep = np.zeros(len(bad), bool)
    keep[k - 8:k + 8] = True
    assert np.array_equal(despike(body, bad, fixed=keep), bad)


def test_a_leg_swinging_fast_for_frames_on_end_is_not_a_spike(body, a_walk):
    """A leg swinging back and forth at 2.4 Hz (the foot over 7 m/s at mid-swing, as legs
    swung up onto a bed): no frame is off its neighbours' line, so nothing is rebuilt."""
    t = np.arange(60) / 30.0
    swing = np.repeat(a_walk[:1], len(t), axis=0)
    swing[:, 3] += 0.6 * np.sin(2 * np.pi * 2.4 * t)  # left hip flexion (rad)
    assert _fastest(body, swing).max() > FOOT_SPEED_BOUND
    assert np.array_equal(despike(body, swing), swing)
