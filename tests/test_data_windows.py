"""Windows: canonical at the first frame exactly as Motion.canonicalize, labels, hints, and
the DIMOS contact score and joint-limit checks they rely on."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ssomotion.body.model import default_body_model
from ssomotion.data import checks
from ssomotion.data import synthetic as syn
from ssomotion.data.posing import BodyGeometry
from ssomotion.data.windows import clip_norm, cut_windows, direction_hint, majority_action, window_starts


@pytest.fixture(scope="module")
def clip():
    bm = default_body_model()
    m = syn.walk(np.random.default_rng(0), BodyGeometry.of(bm))
    return m.transformed(np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]), np.array([3.0, -1.0, 0.0]), bm)


def test_windows_equal_motion_canonicalize(clip):
    bm = default_body_model()
    w = cut_windows(clip, bm, stride=15)
    assert list(w.start) == list(window_starts(len(clip), 30, 15)) and len(w) >= 3
    for i in (0, len(w) - 1):
        s = w.start[i]
        ref = clip.slice(s, s + 30).canonicalize(bm)
        np.testing.assert_allclose(w.motion[i], ref.params, atol=1e-5)
        np.testing.assert_allclose(w.joints[i], ref.joints(bm), atol=1e-5)
        np.testing.assert_allclose(bm.joints(torch.tensor(w.motion[i])).numpy(), w.joints[i], atol=1e-5)
        j0 = w.joints[i, 0]
        assert np.abs(j0[0, :2]).max() < 1e-5  # pelvis above the origin
        x = j0[2] - j0[1]
        assert abs(x[1]) < 1e-5 and x[0] > 0  # facing +y
        frame = w.anchor(i)  # the world anchor maps canonical back to the world
        world = w.joints[i] @ frame.rotation.T + frame.pelvis * [1, 1, 0]
        np.testing.assert_allclose(world, clip.joints(bm)[s : s + 30], atol=1e-4)
    assert (w.action == 0).all()


def test_mirrored_window_stays_canonical(clip):
    bm = default_body_model()
    w = cut_windows(clip.mirror(bm), bm)
    x = w.joints[:, 0, 2] - w.joints[:, 0, 1]
    assert np.abs(x[:, 1]).max() < 1e-5 and (x[:, 0] > 0).all()


def test_majority_action_and_hints():
    assert majority_action(["walk"] * 10 + ["sit"] * 20) == "sit"
    assert majority_action(["", "lie", "walk"]) == "lie"
    assert majority_action(["", ""]) == ""
    d = np.array([[3.0, 4.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.0, 0.0]])
    n = clip_norm(d)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), [1.0, 0.1, 0.0], atol=1e-5)
    goal = np.zeros((22, 3))
    goal[0] = [0.0, 2.0, 0.0]
    h = direction_hint(goal, np.zeros((22, 3)), pelvis_only=True).reshape(22, 3)
    np.testing.assert_allclose(h, np.tile([0.0, 1.0, 0.0], (22, 1)), atol=1e-5)
    h2 = direction_hint(goal, np.zeros((22, 3)), pelvis_only=False).reshape(22, 3)
    assert np.abs(h2[1:]).max() == 0 and h.dtype == np.float32


def test_contact_score_definition():
    t = np.arange(31) / 30
    still = np.zeros((31, 22, 3))
    still[:, [7, 8, 10, 11], 2] = 0.02
    assert checks.contact_score(still) == pytest.approx(1.0)
    sliding = still.copy()
    sliding[:, :, 1] = 1.0 * t[:, None]  # every joint slides at 1 m/s
    assert checks.contact_score(sliding) == pytest.approx(np.exp(-(1.0 - 0.075)), rel=1e-6)
    floating = still.copy()
    floating[:, :, 2] += 0.25  # min foot height 0.27 m
    assert checks.contact_score(floating) == pytest.approx(np.exp(-(0.27 - 0.05)), rel=1e-6)
    batch = np.stack([still, sliding])
    np.testing.assert_allclose(checks.contact_score(batch), [1.0, np.exp(-0.925)], rtol=1e-6)


def test_joint_limits_flag_impossible_knees():
    bp = np.zeros((2, 63))
    bp[0, 9] = np.radians(100)  # left knee (body joint 4 -> columns 9:12), flexion +x
    assert checks.joint_limit_violations(bp) == {}
    bp[1, 9] = np.radians(-40)  # hyper-extension
    bp[1, 3 * 17 + 1] = np.radians(+60)  # left elbow bent backwards (flexion is -y)
    v = checks.joint_limit_violations(bp)
    assert set(v) == {"left_knee", "left_elbow"}
    assert v["left_knee"] == pytest.approx(35, abs=0.5)
