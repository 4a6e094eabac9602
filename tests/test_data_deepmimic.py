"""DeepMimic: the parser on small fixtures in the real format, bad files, and the retargeted
shipped clips checked physically (walks on the floor, get-ups and their reversal)."""

from __future__ import annotations

import json
from functools import lru_cache

import numpy as np
import pytest

from conftest import MOCAP, require_shared
from ssomotion.body.model import default_body_model
from ssomotion.data import checks
from ssomotion.data.posing import BodyGeometry
from ssomotion.data.readers.deepmimic import (
    FRAME_SIZE,
    deepmimic_retargeter,
    parse_deepmimic,
    read_deepmimic,
    read_deepmimic_motions,
    unroll,
)
from ssomotion.errors import InputFileError


def rest_frame(x: float = 0.0, knee: float = 0.0, elbow: float = 0.0, dt: float = 1 / 30) -> list[float]:
    """One frame: standing at rest (identity quaternions), root at height 0.88 above x."""
    q = [1.0, 0.0, 0.0, 0.0]
    side = q + [knee] + q + q + [elbow]
    return [dt, x, 0.8814, 0.0] + q + q + q + side + side


def write_clip(path, frames, loop="none"):
    path.write_text(json.dumps({"Loop": loop, "Frames": frames}))
    return path


def test_parse_frames_and_rates(tmp_path):
    frames = [rest_frame(0.03 * i) for i in range(10)]
    frames[-1][0] = 0.0  # the last duration is 0 in DeepMimic files
    clip = read_deepmimic(write_clip(tmp_path / "c.txt", frames))
    assert len(frames[0]) == FRAME_SIZE == 44
    assert clip.local.shape == (10, 13, 3, 3)
    assert clip.fps == pytest.approx(30.0)
    np.testing.assert_allclose(clip.local[0], np.broadcast_to(np.eye(3), (13, 3, 3)), atol=1e-12)


def test_rest_pose_becomes_upright_smplx_standing_facing_plus_y(tmp_path):
    bm = default_body_model()
    frames = [rest_frame(0.03 * i) for i in range(31)]
    m = read_deepmimic_motions(write_clip(tmp_path / "c.txt", frames), bm, action="walk")[0]
    j = m.joints(bm)
    geom = BodyGeometry.of(bm)
    assert set(m.actions) == {"walk"}
    assert np.abs(checks.sole_heights(j, geom.rest_foot_heights())).max() < 0.01  # flat feet on the floor
    x = j[0, 2] - j[0, 1]
    assert x[0] > 0.1 and abs(x[1]) < 0.01  # DeepMimic +x (forward) -> world +y
    assert j[-1, 0, 1] - j[0, 0, 1] == pytest.approx(0.9 * 0.928, abs=0.05)  # scaled to the body's legs
    assert (j[:, 20:22, 2] < j[:, 16:18, 2] - 0.35).all()  # arms hang
    assert checks.joint_limit_violations(m.body_pose) == {}


def test_knee_and_elbow_angles_flex_the_hinges(tmp_path):
    bm = default_body_model()
    frames = [rest_frame(knee=-1.0, elbow=1.2) for _ in range(4)]
    m = read_deepmimic_motions(write_clip(tmp_path / "c.txt", frames), bm)[0]
    j = m.joints(bm)[0]

    def bend(a, b, c):
        u, v = j[b] - j[a], j[c] - j[b]
        return np.degrees(np.arccos(u @ v / np.linalg.norm(u) / np.linalg.norm(v)))

    assert bend(1, 4, 7) == pytest.approx(57.3, abs=2)  # left hip-knee-ankle: the 1 rad knee angle
    assert bend(16, 18, 20) == pytest.approx(68.8, abs=2)  # left shoulder-elbow-wrist: 1.2 rad
    assert j[7, 1] < j[4, 1] - 0.2  # the flexed shin points backwards (world -y)
    assert j[20, 1] > j[18, 1] + 0.2  # the flexed forearm points forwards
    bp = m.body_pose.reshape(-1, 21, 3)
    assert bp[0, 3, 0] > 0.8 and bp[0, 17, 1] < -1.0  # SMPL-X knee flexion +x, left elbow flexion -y


@pytest.mark.parametrize(
    "data, message",
    [
        ({"Loop": "none"}, "expected a JSON object with 'Frames'"),
        ({"Frames": []}, "zero-length"),
        ({"Frames": [[0.03] * 43]}, "43 numbers"),
        ({"Frames": [rest_frame()[:20] + [float("nan")] + rest_frame()[21:]]}, "NaN"),
        ({"Frames": [[0.0] * 44, [0.0] * 44]}, "durations"),
    ],
)
def test_bad_clips(tmp_path, data, message):
    with pytest.raises(InputFileError, match=message):
        parse_deepmimic(data, tmp_path / "x.txt")


def test_unreadable_json(tmp_path):
    p = tmp_path / "x.txt"
    p.write_text("{not json")
    with pytest.raises(InputFileError, match="not a readable DeepMimic JSON"):
        read_deepmimic(p)


def test_unroll_carries_displacement_and_turn(tmp_path):
    frames = [rest_frame(0.1 * i) for i in range(5)]
    clip = read_deepmimic(write_clip(tmp_path / "c.txt", frames, "wrap")).skeleton_clip()
    u = unroll(clip, 3)
    assert len(u.positions) == 1 + 3 * 4
    np.testing.assert_allclose(u.positions[:, 0, 0], 0.1 * np.arange(13), atol=1e-9)


# --------------------------------------------------------------------------- shipped clips
@lru_cache(maxsize=None)
def _clip(name: str, action: str, cycles: int, rev: str | None):
    path = require_shared(MOCAP / "deepmimic" / name)
    bm = default_body_model()
    return read_deepmimic_motions(path, bm, action, cycles, rev, deepmimic_retargeter(bm))


@pytest.mark.data
@pytest.mark.parametrize("name", ["humanoid3d_walk.txt", "walker/0walk_forward.txt", "walker/turn_left0.txt"])
def test_walks_are_physical(name):
    bm = default_body_model()
    m = _clip(name, "walk", 4, None)[0]
    j = m.joints(bm)
    geom = BodyGeometry.of(bm)
    assert checks.contact_score(j) > 0.93
    sole = checks.sole_heights(j, geom.rest_foot_heights())
    stance = checks.stance_mask(j)
    assert np.abs(sole[stance]).max() < 0.05
    assert checks.floor_penetration(m.vertices(bm)) < 0.03
    assert checks.joint_limit_violations(m.body_pose) == {}
    speed = np.linalg.norm(j[-1, 0, :2] - j[0, 0, :2]) / m.duration
    assert 0.3 < speed < 1.3


@pytest.mark.data
def test_getup_and_its_reversal_as_lying_down():
    bm = default_body_model()
    up, down = _clip("humanoid3d_getup_faceup.txt", "stand_up", 1, "lie")
    assert set(up.actions) == {"stand_up"} and set(down.actions) == {"lie"}
    np.testing.assert_allclose(down.params, up.params[::-1])
    j = up.joints(bm)
    assert j[0, 0, 2] < 0.3 and j[-1, 0, 2] > 0.8  # from lying on the floor to standing
    assert checks.floor_penetration(up.vertices(bm)) < 0.08
