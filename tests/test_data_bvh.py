"""BVH: the parser on small fixtures written in the real format, bad files, and the CMU
retargeting onto the body model checked physically on the shipped clip 131_01."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from conftest import MOCAP, require_shared
from ssomotion.body.model import default_body_model
from ssomotion.data import checks
from ssomotion.data.labels import locomotion_labels, runs
from ssomotion.data.posing import BodyGeometry
from ssomotion.data.readers.bvh import (
    CMU_ASF,
    bvh_retargeter,
    bvh_skeleton_clip,
    naming_scheme,
    parse_bvh,
    read_bvh,
    read_bvh_motion,
)
from ssomotion.errors import InputFileError

TINY = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT Arm
  {
    OFFSET 1 0 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 -2 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.0083333
0 10 0 0 0 0 0 0 0
1 10 2 90 0 0 30 40 50
"""


def test_parse_hierarchy_channels_and_frames():
    bvh = parse_bvh(TINY)
    sk = bvh.skeleton
    assert sk.names == ("Hips", "Arm")
    assert list(sk.parents) == [-1, 0]
    assert sk.channels[1] == ("Zrotation", "Xrotation", "Yrotation")
    np.testing.assert_allclose(sk.offsets[1], [1, 0, 0])
    np.testing.assert_allclose(sk.end_sites[1], [0, -2, 0])
    assert np.isnan(sk.end_sites[0]).all()
    assert bvh.frames.shape == (2, 9)
    assert bvh.fps == pytest.approx(120.0, rel=1e-3)


def test_rotation_channels_compose_in_file_order():
    bvh = parse_bvh(TINY)
    rots, pos = bvh.forward_kinematics()
    # root: Z 90 (then Y 0, X 0); arm: Z 30, X 40, Y 50 intrinsic -> Rz Rx Ry
    root = Rotation.from_euler("ZYX", [90, 0, 0], degrees=True).as_matrix()
    arm = root @ Rotation.from_euler("ZXY", [30, 40, 50], degrees=True).as_matrix()
    np.testing.assert_allclose(rots[1, 0], root, atol=1e-12)
    np.testing.assert_allclose(rots[1, 1], arm, atol=1e-12)
    np.testing.assert_allclose(pos[1, 0], [1, 10, 2])
    np.testing.assert_allclose(pos[1, 1], [1, 10, 2] + root @ [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(pos[0, 1], [1, 10, 0])


@pytest.mark.parametrize(
    "text, message",
    [
        (TINY.replace("MOTION", "MOTON"), "no MOTION"),
        (TINY.replace("Frames: 2", "Frames: 5"), "truncated"),
        (TINY.replace("Frames: 2", "Frames: 0").rsplit("\n", 3)[0] + "\n", "zero-length"),
        (TINY.replace("CHANNELS 3 Zrotation Xrotation Yrotation", "CHANNELS 3 Zrotation Xrotation Wrotation"), "bad channels"),
        (TINY.replace("0 10 0 0 0 0 0 0 0\n", "0 10 0 0 0 0 0 0\n"), "numbers"),
        (TINY.replace("  }\n}\nMOTION", "  }\nMOTION"), "unclosed"),
        (TINY.replace("0 10 0 0 0 0 0 0 0", "0 10 0 0 zero 0 0 0 0"), "bad number"),
    ],
)
def test_bad_bvh_text_is_one_line_error(text, message):
    with pytest.raises(InputFileError, match=message) as e:
        parse_bvh(text, "clip.bvh")
    assert "\n" not in str(e.value) and "clip.bvh" in str(e.value)


def test_missing_file(tmp_path):
    with pytest.raises(InputFileError, match="no such BVH file"):
        read_bvh(tmp_path / "nope.bvh")


# --------------------------------------------------------------------------- CMU fixtures
#: The CMU ASF-converted skeleton (joint, parent, offset), as in the real files' hierarchy.
CMU_JOINTS = [
    ("Hips", None, (0, 0, 0)), ("LHipJoint", "Hips", (0, 0, 0)), ("LeftHip", "LHipJoint", (1.25, -1.64, 0.72)),
    ("LeftKnee", "LeftHip", (2.49, -6.85, 0)), ("LeftAnkle", "LeftKnee", (2.37, -6.51, 0)),
    ("LeftToe", "LeftAnkle", (0.15, -0.41, 2.21)), ("RHipJoint", "Hips", (0, 0, 0)),
    ("RightHip", "RHipJoint", (-1.18, -1.64, 0.72)), ("RightKnee", "RightHip", (-2.47, -6.77, 0)),
    ("RightAnkle", "RightKnee", (-2.38, -6.55, 0)), ("RightToe", "RightAnkle", (-0.17, -0.48, 2.03)),
    ("lowerback", "Hips", (0, 0, 0)), ("Chest", "lowerback", (-0.02, 1.99, 0)), ("Chest2", "Chest", (-0.01, 1.99, -0.01)),
    ("lowerneck", "Chest2", (0, 0, 0)), ("Neck", "lowerneck", (0, 1.61, 0.11)), ("Head", "Neck", (-0.01, 1.6, 0.01)),
    ("LeftCollar", "Chest2", (0, 0, 0)), ("LeftShoulder", "LeftCollar", (3.05, 1.47, -0.02)),
    ("LeftElbow", "LeftShoulder", (0, -4.25, 0)), ("LeftWrist", "LeftElbow", (0, -3.28, 0)),
    ("lhand", "LeftWrist", (0, 0, 0)), ("LFingers", "lhand", (0, -0.66, 0)), ("LThumb", "LeftWrist", (0, 0, 0)),
    ("RightCollar", "Chest2", (0, 0, 0)), ("RightShoulder", "RightCollar", (-3.05, 1.47, -0.02)),
    ("RightElbow", "RightShoulder", (0, -4.25, 0)), ("RightWrist", "RightElbow", (0, -3.28, 0)),
    ("rhand", "RightWrist", (0, 0, 0)), ("RFingers", "rhand", (0, -0.66, 0)), ("RThumb", "RightWrist", (0, 0, 0)),
]  # fmt: skip
END_SITES = {"LeftToe": (0, 0, 1.13), "RightToe": (0, 0, 1.05), "Head": (0, 1.63, 0), "LFingers": (0, -0.53, 0),
             "RFingers": (0, -0.53, 0), "LThumb": (0, -0.54, 0.54), "RThumb": (0, -0.54, 0.54)}  # fmt: skip


def write_cmu_bvh(path, frames: np.ndarray, joints=CMU_JOINTS, frame_time: float = 1 / 120) -> None:
    """A BVH file with the CMU skeleton (channels: root 6, others ZYX) and ``frames``."""
    children = {}
    for name, parent, _ in joints:
        children.setdefault(parent, []).append(name)
    offsets = {n: o for n, _, o in joints}
    lines = ["HIERARCHY"]

    def block(name, depth):
        pad = "  " * depth
        head = "ROOT" if depth == 0 else "JOINT"
        lines.append(f"{pad}{head} {name}")
        lines.append(pad + "{")
        lines.append(f"{pad}  OFFSET {' '.join(map(str, offsets[name]))}")
        chans = "6 Xposition Yposition Zposition Zrotation Yrotation Xrotation" if depth == 0 else "3 Zrotation Yrotation Xrotation"
        lines.append(f"{pad}  CHANNELS {chans}")
        for c in children.get(name, []):
            block(c, depth + 1)
        if name in END_SITES:
            lines.extend([f"{pad}  End Site", pad + "  {", f"{pad}    OFFSET {' '.join(map(str, END_SITES[name]))}", pad + "  }"])
        lines.append(pad + "}")

    block(joints[0][0], 0)
    lines += ["MOTION", f"Frames: {len(frames)}", f"Frame Time: {frame_time}"]
    lines += [" ".join(f"{v:.5f}" for v in row) for row in frames]
    path.write_text("\n".join(lines) + "\n")


def standing_frames(n: int, joints=CMU_JOINTS) -> np.ndarray:
    """Frames of the rest pose standing with the toes on y = 0 (root height 16.9)."""
    f = np.zeros((n, 6 + 3 * (len(joints) - 1)))
    f[:, 1] = 16.9
    f[:, 2] = np.linspace(0, 10, n)  # drifting forward along +z, file units
    return f


def test_cmu_naming_scheme_and_rest_corrections(tmp_path):
    write_cmu_bvh(tmp_path / "a.bvh", standing_frames(8))
    bvh = read_bvh(tmp_path / "a.bvh")
    assert naming_scheme(bvh) is CMU_ASF
    bm = default_body_model()
    r = bvh_retargeter(bvh, bm)
    assert 0.04 < r.scale < 0.07  # CMU units are about 1/0.45 inch
    np.testing.assert_allclose(r.A, np.eye(3), atol=1e-9)  # CMU rests face +z, left +x, up +y, as SMPL-X
    # arms hang down in the CMU rest pose: the shoulders' correction lowers the T-pose arm ~90 degrees
    for side, sign in (("left", -1), ("right", 1)):
        angle = Rotation.from_matrix(r.C[f"{side}_shoulder"]).as_rotvec()
        assert abs(np.degrees(angle[2]) - sign * 90) < 8


def test_cmu_rest_pose_retargets_to_upright_body_on_floor(tmp_path):
    write_cmu_bvh(tmp_path / "a.bvh", standing_frames(13))
    bm = default_body_model()
    m = read_bvh_motion(tmp_path / "a.bvh", bm)
    assert m.fps == 30 and len(m) == 4  # 13 frames at 120 fps span 0.1 s: 4 frames at 30 fps
    j = m.joints(bm)
    geom = BodyGeometry.of(bm)
    # upright, feet on the floor, arms hanging (wrists well below the shoulders), facing +y (CMU +z)
    assert np.abs(checks.sole_heights(j, geom.rest_foot_heights())).max() < 0.03
    assert (j[:, 20:22, 2] < j[:, 16:18, 2] - 0.35).all()
    assert j[0, 15, 2] > 1.4
    x = j[0, 2] - j[0, 1]
    assert x[0] > 0.1 and abs(x[1]) < 0.02  # right hip on +x: facing +y
    assert j[-1, 0, 1] - j[0, 0, 1] > 0.3  # the root moved forward along CMU +z -> world +y


def test_unknown_joint_names_are_listed(tmp_path):
    joints = CMU_JOINTS + [("Tail", "Hips", (0, -1, -1)), ("Wing", "Chest2", (0, 1, -1))]
    write_cmu_bvh(tmp_path / "odd.bvh", standing_frames(4, joints), joints)
    with pytest.raises(InputFileError, match=r"unknown BVH joint names \['Tail', 'Wing'\]"):
        read_bvh_motion(tmp_path / "odd.bvh", default_body_model())


def test_nan_frames_reject_the_clip_with_its_id(tmp_path):
    f = standing_frames(8)
    f[3, 10] = np.nan
    write_cmu_bvh(tmp_path / "bad.bvh", f)
    with pytest.raises(InputFileError, match=r"clip cmu_bvh/bad: 1 frame\(s\) with NaN"):
        read_bvh_motion(tmp_path / "bad.bvh", default_body_model())


# --------------------------------------------------------------------------- the real clip
@lru_cache(maxsize=1)
def _retargeted_131_01():
    path = require_shared(MOCAP / "cmu" / "131_01.bvh")
    bm = default_body_model()
    bvh = read_bvh(path)
    clip = bvh_skeleton_clip(bvh)
    r = bvh_retargeter(bvh, bm, clip)
    m = read_bvh_motion(path, bm)
    return bm, r, clip, m


@pytest.mark.data
def test_131_01_pelvis_follows_scaled_root():
    """The pelvis follows the scaled CMU root, up to one vertical floor-alignment offset
    (SMPL-X's ankles sit higher above the soles than CMU's), within 5 cm while walking."""
    bm, r, clip, m = _retargeted_131_01()
    root = r._to_world(clip, clip.positions[::4, 0])[: len(m)]  # 120 -> 30 fps keeps every 4th frame
    j = m.joints(bm)
    assert len(m) == (len(clip.positions) - 1) // 4 + 1
    walk = np.array([a == "walk" for a in locomotion_labels(j)])
    d = j[:, 0] - root
    assert np.abs(d[:, :2]).max() < 0.02
    offset = np.median(d[walk, 2])
    assert abs(offset) < 0.06
    err = np.linalg.norm(d - [0.0, 0.0, offset], axis=1)
    assert err[walk].max() < 0.05, err[walk].max()


@pytest.mark.data
def test_131_01_feet_stay_on_the_floor_in_stance():
    bm, _, _, m = _retargeted_131_01()
    j = m.joints(bm)
    geom = BodyGeometry.of(bm)
    walk = np.array([a == "walk" for a in locomotion_labels(j)])
    assert walk.mean() > 0.4
    sole = checks.sole_heights(j, geom.rest_foot_heights())
    stance = checks.stance_mask(j) & walk[:, None]
    assert stance.sum() > 100
    assert np.abs(sole[stance]).max() < 0.05
    assert checks.floor_penetration(m.vertices(bm)[walk]) < 0.03
    for a, b in runs(tuple("walk" if w else "" for w in walk)):
        if b - a >= 10:
            assert checks.joint_limit_violations(m.body_pose[a:b], tolerance_deg=20) == {}
