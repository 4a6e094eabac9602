"""``ssomotion export``: AMASS-style SMPL-X .npz and BVH, checked against oracles.

* AMASS: the project's own AMASS reader reads the file back to the motion's ``params``, and
  ``smplx.SMPLX`` (AMASS's way: flat hand mean, the file's own arrays) gives its joints.
* BVH: parsed by the independent ``bvh`` package from PyPI, posed by forward kinematics
  written here from the BVH rules with scipy (not the exporter's roma code), gives the
  motion's joints; also through the project's own BVH reader.
* The CLI: both motion layouts in, bad inputs out with exit code 2 and nothing written.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from bvh import Bvh
from scipy.spatial.transform import Rotation

from ssomotion.body import skeleton as sk
from ssomotion.body.model import default_body_model
from ssomotion.body.motion import Motion
from ssomotion.body.motion_file import FORMAT, read_motion_file, write_motion_file
from ssomotion.body.rotations import Y_UP_TO_Z_UP_FACING_Y
from ssomotion.cli import main
from ssomotion.data.readers.amass import read_amass
from ssomotion.data.readers.bvh import read_bvh
from ssomotion.data.retarget import floor_offset, shift_up
from ssomotion.errors import InputFileError, ValueRangeError
from ssomotion.export import export_motion
from ssomotion.model.config import FPS

REPO = Path(__file__).resolve().parents[1]
MM = 1e-3
#: File axes -> the Z-up world, as ``world = file_point @ TO_WORLD[up]`` (rows: the file's
#: x, y, z axes in the world). A Y-up file has (x, y, z)_file = (x, z, -y)_world.
TO_WORLD = {"z": np.eye(3), "y": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])}


@pytest.fixture(scope="module")
def body():
    return default_body_model()


def make_motion(body, frames: int = 45, seed: int = 0) -> Motion:
    """A turning, bending clip with large rotations (some joints near the ZYX gimbal
    lock, some past 180 degrees of a channel), resting on the floor."""
    rng = np.random.default_rng(seed)
    t = np.arange(frames) / FPS
    yaw = Rotation.from_euler("z", 2.5 * t[:, None])
    tilt = Rotation.from_rotvec(rng.normal(0, 0.15, (frames, 3)))
    orient = yaw * tilt * Rotation.from_matrix(Y_UP_TO_Z_UP_FACING_Y.numpy().astype(np.float64))
    pose = 0.5 * np.sin(2 * np.pi * 0.7 * t[:, None] + rng.uniform(0, 6, 63)) + rng.normal(0, 0.05, (frames, 63))
    pose[:, 3 * 15 : 3 * 16] = Rotation.from_euler("ZYX", np.c_[np.full(frames, 30), np.linspace(80, 100, frames), np.full(frames, -20)], degrees=True).as_rotvec()  # left shoulder crosses Y = 90
    pose[:, 3 * 17 : 3 * 18] = Rotation.from_euler("z", np.linspace(150, 230, frames)[:, None], degrees=True).as_rotvec()  # left elbow wraps past 180
    transl = np.c_[1.5 * np.cos(t), 0.8 * t, 0.05 * np.sin(3 * t)]
    params = np.concatenate([orient.as_rotvec(), pose, transl], axis=1)
    m = Motion(params, fps=FPS, actions=("walk",) * frames, source="test")
    return shift_up(m, -floor_offset(m, body))


@pytest.fixture(scope="module")
def motion(body) -> Motion:
    return make_motion(body)


@pytest.fixture(scope="module")
def joints(motion, body) -> np.ndarray:
    return motion.joints(body).astype(np.float64)


def write_synthesis_file(path: Path, motion: Motion, body, older: bool = False) -> Path:
    """A motion in the layout ``ssomotion synthesize`` writes (``older``: the first
    version's, without round_frames / history)."""
    arrays = dict(params=motion.params, joints=motion.joints(body), fps=np.int64(round(motion.fps)),
                  action=np.array(motion.actions), task=np.zeros(len(motion), np.int64),
                  instruction=np.array("walk to the bed"), scene=np.array("demo"), seed=np.int64(0),
                  checkpoint=np.array(""), body_model=np.array(body.describe()), timeouts=np.zeros(1, np.int64))  # fmt: skip
    if not older:
        arrays.update(round_frames=np.int64(30), history=np.int64(5))
    np.savez_compressed(path, **arrays)
    return path


# ---------------------------------------------------------------------- reading motions


def test_reads_both_motion_layouts(tmp_path, motion, body):
    saved = read_motion_file(write_motion_file(tmp_path / "clip.npz", motion)).motion
    synth = read_motion_file(write_synthesis_file(tmp_path / "motion.npz", motion, body)).motion
    older = read_motion_file(write_synthesis_file(tmp_path / "old.npz", motion, body, older=True)).motion
    for m in (saved, synth, older):
        np.testing.assert_array_equal(m.params, motion.params)
        assert m.fps == FPS and m.actions == motion.actions
    np.savez(tmp_path / "bare.npz", params=motion.params)
    bare = read_motion_file(tmp_path / "bare.npz").motion
    assert bare.fps == FPS and bare.actions == ("",) * len(motion)


@pytest.mark.parametrize("case", ["amass", "foreign", "text", "nan", "nan_tagged", "shape", "missing"])
def test_read_motion_file_refuses(tmp_path, motion, case):
    path = tmp_path / "in.npz"
    if case == "amass":
        np.savez(path, poses=np.zeros((3, 165)), trans=np.zeros((3, 3)))
    elif case == "foreign":
        np.savez(path, foo=np.zeros(3))
    elif case == "text":
        path.write_text("hello\n")
    elif case in ("nan", "nan_tagged"):
        p = motion.params.copy()
        p[3, 10] = np.nan
        extra = {"format": np.array(FORMAT), "action": np.array(motion.actions)} if case == "nan_tagged" else {}
        np.savez(path, params=p, fps=np.array(30.0), **extra)
    elif case == "shape":
        np.savez(path, params=np.zeros((4, 66)))
    else:
        path = tmp_path / "absent.npz"
    with pytest.raises(InputFileError) as e:
        read_motion_file(path)
    msg = str(e.value)
    assert str(path) in msg and "\n" not in msg
    if case == "amass":
        assert "AMASS" in msg
    if case in ("foreign", "text"):
        assert FORMAT in msg and "(T, 69)" in msg
    if case.startswith("nan"):
        assert "NaN" in msg


# ---------------------------------------------------------------------- AMASS


def test_amass_arrays(tmp_path, motion, body):
    out = export_motion(motion, tmp_path / "amass.npz", body)
    with np.load(out, allow_pickle=False) as z:
        assert {"poses", "trans", "betas", "gender", "mocap_frame_rate", "surface_model_type"} <= set(z.files)
        assert z["poses"].shape == (len(motion), 165) and z["trans"].shape == (len(motion), 3)
        np.testing.assert_array_equal(z["poses"][:, 66:], 0.0)
        np.testing.assert_allclose(z["poses"][:, :66], motion.params[:, :66])
        np.testing.assert_allclose(z["trans"], motion.transl)
        assert str(z["surface_model_type"]) == "smplx" and str(z["gender"]) == body.gender
        assert float(z["mocap_frame_rate"]) == FPS
        np.testing.assert_array_equal(z["betas"], np.zeros(body.num_betas))


def test_amass_reads_back_to_the_same_params(tmp_path, motion, body):
    back = read_amass(export_motion(motion, tmp_path / "01_01_stageii.npz", body), body)
    assert back.fps == motion.fps and len(back) == len(motion)
    np.testing.assert_allclose(back.params, motion.params, atol=2e-6)


def test_amass_smplx_forward_gives_the_joints(tmp_path, motion, body, joints):
    import smplx

    out = export_motion(motion, tmp_path / "amass.npz", body)
    with np.load(out, allow_pickle=False) as z:
        poses, trans, betas, gender = z["poses"], z["trans"], z["betas"], str(z["gender"])
    n = len(poses)
    model = smplx.SMPLX(model_path=str(body.path), gender=gender, num_betas=len(betas), use_pca=False,
                        flat_hand_mean=True, use_face_contour=False, batch_size=n, dtype=torch.float64)  # fmt: skip
    f = lambda a: torch.as_tensor(np.asarray(a, np.float64))  # noqa: E731
    with torch.no_grad():
        o = model(global_orient=f(poses[:, :3]), body_pose=f(poses[:, 3:66]), jaw_pose=f(poses[:, 66:69]),
                  leye_pose=f(poses[:, 69:72]), reye_pose=f(poses[:, 72:75]), left_hand_pose=f(poses[:, 75:120]),
                  right_hand_pose=f(poses[:, 120:165]), transl=f(trans), betas=f(np.tile(betas, (n, 1))),
                  expression=torch.zeros(n, 10, dtype=torch.float64))  # fmt: skip
    err = np.linalg.norm(o.joints[:, : sk.NUM_BODY_JOINTS].numpy() - joints, axis=-1)
    assert err.max() < MM, err.max()


# ---------------------------------------------------------------------- BVH


def oracle_fk(path: Path) -> tuple[list[str], list[int], np.ndarray, float]:
    """Parse ``path`` with the ``bvh`` package and pose it by the BVH rules: a joint's
    world rotation is its parent's times ``R(ch1) R(ch2) R(ch3)`` (channels in the listed
    order, degrees), its position its parent's plus the parent's world rotation times its
    OFFSET (the root: OFFSET + position channels). Returns names, parents, joints (F, J, 3)
    and the frame time."""
    doc = Bvh(path.read_text())
    names = doc.get_joints_names()
    parents = [doc.joint_parent_index(n) for n in names]
    frames = doc.nframes
    assert len(doc.frames) == frames
    rots, pos = [None] * len(names), np.zeros((frames, len(names), 3))
    for j, name in enumerate(names):
        chans = doc.joint_channels(name)
        offset = np.array(doc.joint_offset(name))
        rot_ch = [c for c in chans if c.endswith("rotation")]
        angles = np.array(doc.frames_joint_channels(name, rot_ch))
        local = Rotation.from_euler("".join(c[0] for c in rot_ch).upper(), angles, degrees=True)  # upper: intrinsic
        if parents[j] < 0:
            rots[j] = local
            pos[:, j] = offset + np.array(doc.frames_joint_channels(name, ["Xposition", "Yposition", "Zposition"]))
        else:
            p = parents[j]
            rots[j] = rots[p] * local
            pos[:, j] = pos[:, p] + rots[p].apply(offset)
    return names, parents, pos, doc.frame_time


@pytest.mark.parametrize("up", ["z", "y"])
def test_bvh_oracle_gives_the_joints(tmp_path, motion, body, joints, up):
    out = export_motion(motion, tmp_path / f"m_{up}.bvh", body, up=up)
    names, parents, pos, frame_time = oracle_fk(out)
    assert sorted(names) == sorted(sk.BODY_JOINT_NAMES) and names[0] == "pelvis"
    for name, parent in zip(names, parents):
        expected = sk.BODY_PARENTS[sk.BODY_JOINT_NAMES.index(name)]
        assert (parent < 0 and expected < 0) or names[parent] == sk.BODY_JOINT_NAMES[expected]
    assert frame_time == pytest.approx(1 / FPS, abs=1e-8)
    order = [names.index(n) for n in sk.BODY_JOINT_NAMES]
    world = pos[:, order] @ TO_WORLD[up]
    err = np.linalg.norm(world - joints, axis=-1)
    assert err.max() < MM, err.max()
    # the project's own BVH reader agrees
    rot, pos2 = read_bvh(out).forward_kinematics()
    assert np.abs(pos2 - pos).max() < 1e-9


def test_bvh_y_up_is_the_z_up_file_rotated(tmp_path, motion, body):
    _, _, pz, _ = oracle_fk(export_motion(motion, tmp_path / "z.bvh", body, up="z"))
    _, _, py, _ = oracle_fk(export_motion(motion, tmp_path / "y.bvh", body, up="y"))
    np.testing.assert_allclose(py[..., 1], pz[..., 2], atol=1e-5)  # y up = old z
    np.testing.assert_allclose(py[..., 2], -pz[..., 1], atol=1e-5)
    np.testing.assert_allclose(py[..., 0], pz[..., 0], atol=1e-5)


@pytest.mark.parametrize("up", ["z", "y"])
def test_bvh_rest_pose_stands_up_facing_world_plus_y(tmp_path, motion, body, up):
    text = export_motion(motion.slice(0, 1), tmp_path / "rest.bvh", body, up=up).read_text()
    head, _, tail = text.partition("MOTION")
    rest_file = tmp_path / "zero.bvh"
    rest_file.write_text(head + "MOTION\nFrames: 1\nFrame Time: 0.0333333\n" + " ".join(["0"] * 69) + "\n")
    names, _, pos, _ = oracle_fk(rest_file)
    p = pos[0] @ TO_WORLD[up]  # in the Z-up world
    pelvis, head_j = p[names.index("pelvis")], p[names.index("head")]
    np.testing.assert_allclose(pelvis, 0.0, atol=1e-9)
    assert head_j[2] - pelvis[2] > 0.4 and abs(head_j[0]) < 0.02  # upright
    # facing +y: the body's right (right hip - left hip) is world +x
    right = p[names.index("right_hip")] - p[names.index("left_hip")]
    assert right[0] > 0.1 and abs(right[2]) < 0.02
    assert text.count("End Site") == 5  # head, feet, wrists


def test_bvh_channels_and_units(tmp_path, motion, body):
    text = export_motion(motion, tmp_path / "m.bvh", body).read_text()
    assert text.count("CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation") == 1
    assert text.count("CHANNELS 3 Zrotation Yrotation Xrotation") == sk.NUM_BODY_JOINTS - 1
    frames = np.array([[float(v) for v in line.split()] for line in text.split("Frame Time:")[1].splitlines()[1:]])
    assert frames.shape == (len(motion), 6 + 3 * (sk.NUM_BODY_JOINTS - 1))
    # metres: the root's height is the pelvis's, about 0.9 m for a standing adult
    assert 0.5 < np.median(frames[:, 2]) < 1.3
    # angles are unwrapped: no 360-degree jumps between frames
    assert np.abs(np.diff(frames[:, 3:], axis=0)).max() < 90


def test_bvh_with_betas(tmp_path, body):
    m = make_motion(body, frames=6, seed=3).replace(betas=np.linspace(-1, 1, 10))
    _, _, pos, _ = oracle_fk(export_motion(m, tmp_path / "b.bvh", body))
    names = [n for n in Bvh((tmp_path / "b.bvh").read_text()).get_joints_names()]
    err = np.linalg.norm(pos[:, [names.index(n) for n in sk.BODY_JOINT_NAMES]] - m.joints(body), axis=-1)
    assert err.max() < MM


# ---------------------------------------------------------------------- writing


def test_unknown_suffix_and_up(tmp_path, motion, body):
    with pytest.raises(ValueRangeError, match=r"\.npz or \.bvh"):
        export_motion(motion, tmp_path / "m.fbx", body)
    with pytest.raises(ValueRangeError, match="Z up"):
        export_motion(motion, tmp_path / "m.npz", body, up="y")
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize("suffix", [".bvh", ".npz"])
def test_failed_write_leaves_the_old_output_whole(tmp_path, motion, body, monkeypatch, suffix):
    out = tmp_path / f"old{suffix}"
    out.write_bytes(b"previous export")

    def half_then_fail(self, data, *a, **k):
        Path.write_bytes(self, data[: len(data) // 2].encode() if isinstance(data, str) else data[: len(data) // 2])
        raise OSError("disk full")

    def savez_half(file, **arrays):
        Path(file).write_bytes(b"PK\x03\x04 half")
        raise OSError("disk full")

    monkeypatch.setattr(Path, "write_text", half_then_fail)
    monkeypatch.setattr(np, "savez_compressed", savez_half)
    with pytest.raises(OSError, match="disk full"):
        export_motion(motion, out, body)
    assert out.read_bytes() == b"previous export"
    assert [p.name for p in tmp_path.iterdir()] == [out.name]  # no temporary file left


# ---------------------------------------------------------------------- CLI


def run_cli(capsys, *argv) -> tuple[int, str, str]:
    rc = main(["export", *map(str, argv)])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def test_cli_exports_both_layouts(tmp_path, motion, body, joints, capsys):
    synth = write_synthesis_file(tmp_path / "motion.npz", motion, body)
    rc, out, _ = run_cli(capsys, synth, "-o", tmp_path / "out.bvh", "--up", "y")
    assert rc == 0 and "wrote" in out and "Y up" in out
    _, _, pos, _ = oracle_fk(tmp_path / "out.bvh")
    names = Bvh((tmp_path / "out.bvh").read_text()).get_joints_names()
    world = pos[:, [names.index(n) for n in sk.BODY_JOINT_NAMES]] @ TO_WORLD["y"]
    assert np.linalg.norm(world - joints, axis=-1).max() < MM
    saved = write_motion_file(tmp_path / "clip.npz", motion)
    rc, out, _ = run_cli(capsys, saved, "-o", tmp_path / "amass.npz")
    assert rc == 0 and "AMASS" in out
    np.testing.assert_allclose(read_amass(tmp_path / "amass.npz", body).params, motion.params, atol=2e-6)


@pytest.mark.parametrize("case", ["foreign", "nan", "suffix", "up", "missing", "same"])
def test_cli_bad_input_exit_2_nothing_written(tmp_path, motion, body, capsys, case):
    src = write_synthesis_file(tmp_path / "motion.npz", motion, body)
    out = tmp_path / "out" / "m.bvh"
    expect = str(src)
    if case == "foreign":
        np.savez(src, poses=np.zeros((3, 165)), trans=np.zeros((3, 3)), mocap_frame_rate=np.array(30.0))
    elif case == "nan":
        p = motion.params.copy()
        p[0, 0] = np.inf
        np.savez(src, params=p)
    elif case == "suffix":
        out, expect = tmp_path / "m.fbx", ".fbx"
    elif case == "up":
        out, expect = tmp_path / "m.npz", "--up y"
    elif case == "missing":
        src = tmp_path / "absent.npz"
        expect = str(src)
    else:
        out = src
    extra = ["--up", "y"] if case == "up" else []
    before = sorted(p.name for p in tmp_path.rglob("*"))
    rc, stdout, err = run_cli(capsys, src, "-o", out, *extra)
    assert rc == 2 and stdout == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ssomotion export: error:") and expect in lines[0], err
    assert sorted(p.name for p in tmp_path.rglob("*")) == before  # nothing written


@pytest.mark.slow
def test_cli_subprocess(tmp_path, motion):
    """The installed entry point, as a user runs it: success and a bad file."""
    src = write_motion_file(tmp_path / "clip.npz", motion)
    ok = subprocess.run([sys.executable, "-m", "ssomotion", "export", str(src), "-o", str(tmp_path / "m.bvh")],
                        capture_output=True, text=True, cwd=REPO, timeout=300)  # fmt: skip
    assert ok.returncode == 0, ok.stderr
    assert (tmp_path / "m.bvh").read_text().startswith("HIERARCHY\nROOT pelvis\n")
    (tmp_path / "bad.npz").write_text("not a zip")
    bad = subprocess.run([sys.executable, "-m", "ssomotion", "export", str(tmp_path / "bad.npz"), "-o", str(tmp_path / "x.npz")],
                         capture_output=True, text=True, cwd=REPO, timeout=300)  # fmt: skip
    assert bad.returncode == 2 and str(tmp_path / "bad.npz") in bad.stderr and len(bad.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x.npz").exists()
