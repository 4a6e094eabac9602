"""AMASS SMPL-X reader on fixtures in the real layout: 30 fps resampling, SMPL-H refused,
bad arrays and files."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from ssomotion.body.model import default_body_model
from ssomotion.data.readers.amass import amass_key, load_amass_arrays, read_amass
from ssomotion.errors import InputFileError


def smplx_arrays(n: int = 41, rng_seed: int = 0) -> dict:
    rng = np.random.default_rng(rng_seed)
    poses = np.zeros((n, 165))
    poses[:, :3] = Rotation.from_euler("x", 90, degrees=True).as_rotvec()  # upright in the Z-up G release
    t = np.linspace(0, 1, n)[:, None]
    poses[:, 3:66] = 0.3 * np.sin(2 * np.pi * t + rng.uniform(0, 6, 63))
    trans = np.concatenate([np.zeros((n, 1)), 1.0 * t, np.full((n, 1), 0.9)], axis=1)
    return {"poses": poses, "trans": trans, "betas": np.zeros(16), "gender": np.array("neutral")}


def write(path, rate_key="mocap_frame_rate", fps=60.0, **arrays):
    arrays = {**smplx_arrays(), **arrays}
    if rate_key:
        arrays[rate_key] = np.array(fps)
    np.savez(path, **arrays)
    return path


def test_reads_and_resamples_to_30_fps_by_slerp(tmp_path):
    bm = default_body_model()
    src = smplx_arrays()
    m = read_amass(write(tmp_path / "01_01_stageii.npz", fps=50.0), bm)
    n_out = int(round(40 * 30 / 50)) + 1
    assert m.fps == 30 and len(m) == n_out
    # frame k of the output sits at source time k * 50 / 30 frames
    k = 7
    s = k * 50 / 30
    i0 = int(np.floor(s))
    w = s - i0
    for joint in (1, 5, 20):
        a = src["poses"][[i0, i0 + 1], 3 * joint : 3 * joint + 3]
        expect = Slerp([0, 1], Rotation.from_rotvec(a))([w]).as_rotvec()[0]
        np.testing.assert_allclose(m.params[k, 3 * joint : 3 * joint + 3], expect, atol=1e-5)
    np.testing.assert_allclose(m.params[k, 66:68], (1 - w) * src["trans"][i0, :2] + w * src["trans"][i0 + 1, :2], atol=1e-5)


def test_old_frame_rate_key(tmp_path):
    a = load_amass_arrays(write(tmp_path / "x_poses.npz", rate_key="mocap_framerate", fps=120.0))
    assert a["fps"] == 120.0


def test_smplh_is_named(tmp_path):
    p = write(tmp_path / "h.npz", poses=np.zeros((10, 156)), trans=np.zeros((10, 3)))
    with pytest.raises(InputFileError, match="SMPL-H sequence \\(156 pose numbers"):
        read_amass(p, default_body_model())


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(rate_key=None), "no frame rate"),
        (dict(poses=np.zeros((0, 165)), trans=np.zeros((0, 3))), "zero-length"),
        (dict(poses=np.zeros((10, 100)), trans=np.zeros((10, 3))), "poses must be"),
        (dict(trans=np.zeros((5, 3))), "trans must be"),
        (dict(fps=0.0), "frame rate must be > 0"),
    ],
)
def test_bad_sequences(tmp_path, kwargs, message):
    with pytest.raises(InputFileError, match=message):
        read_amass(write(tmp_path / "b.npz", **kwargs), default_body_model())


def test_nan_frames_reject_the_clip_with_its_id(tmp_path):
    poses = smplx_arrays()["poses"]
    poses[5, 10] = np.inf
    with pytest.raises(InputFileError, match=r"clip amass/\w+/07_01: 1 frame\(s\) with NaN"):
        read_amass(write(tmp_path / "07_01_poses.npz", poses=poses), default_body_model())


def test_not_npz_and_pickled_arrays(tmp_path):
    p = tmp_path / "junk.npz"
    p.write_bytes(b"PK\x03\x04garbage")
    with pytest.raises(InputFileError, match="not a readable .npz"):
        read_amass(p, default_body_model())
    q = tmp_path / "obj.npz"
    np.savez(q, poses=np.array([object()], dtype=object), trans=np.zeros((1, 3)))
    with pytest.raises(InputFileError, match="without pickle"):
        read_amass(q, default_body_model())
    with pytest.raises(InputFileError, match="no such AMASS file"):
        read_amass(tmp_path / "none.npz", default_body_model())


def test_amass_key_matches_babel_feat_p():
    assert amass_key("CMU/CMU/07/07_01_poses.npz") == amass_key("/data/amass_x/CMU/07/07_01_stageii.npz") == "07/07_01"
