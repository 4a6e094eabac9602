"""The one motion file format (:mod:`ssomotion.body.motion_file`): version 2 round trips with
its metadata, the layouts older code wrote still open (each written here the way that code
wrote it), the synthesis output is the same arrays as before plus the tag, writes are
atomic, and bad input is one line naming the file."""

from __future__ import annotations

import numpy as np
import pytest

import ssomotion.io
from ssomotion.body.model import default_body_model
from ssomotion.body.motion import Motion
from ssomotion.body.motion_file import CORE_KEYS, FORMAT, FORMAT_V1, MotionFile, read_motion_file, write_motion_file
from ssomotion.errors import InputFileError, ValueRangeError
from ssomotion.synthesis.api import save_motion
from ssomotion.synthesis.events import RolloutResult
from ssomotion.synthesis.rollout import RolloutConfig
from viewer.motion import load_motion

T = 12


@pytest.fixture(scope="module")
def body():
    return default_body_model()


def clip(n: int = T, seed: int = 0) -> Motion:
    rng = np.random.default_rng(seed)
    params = rng.normal(0, 0.2, (n, 69)).astype(np.float32)
    params[:, 66:] = np.c_[np.linspace(0, 1, n), np.zeros(n), np.full(n, 0.9)]
    return Motion(params, fps=30.0, actions=("walk",) * (n - 4) + ("sit",) * 4, source="test clip")


@pytest.fixture(scope="module")
def result():
    """A two-sample rollout result (sample 0 shorter, padded with its last frame)."""
    a, b = clip(T, 1).params, clip(T + 5, 2).params
    params = np.stack([np.concatenate([a, np.repeat(a[-1:], 5, 0)]), b]).astype(np.float32)
    acts = ("walk",) * (T - 4) + ("sit",) * 4
    return RolloutResult(
        params=params, lengths=np.array([T, T + 5], np.int64),
        sample_actions=(acts + ("sit",) * 5, ("walk",) * (T + 5)),
        sample_tasks=np.array([[0] * (T - 4) + [1] * 9, [0] * (T + 5)], np.int64),
        sample_timeouts=((1,), ()), rounds=1,
    )  # fmt: skip


# ---------------------------------------------------------------------- the old writers, as today's code wrote


def write_v1(path, motion: Motion):
    """``Motion.save`` before version 2 (format ``ssomotion.motion/1``)."""
    arrays = dict(format=np.array("ssomotion.motion/1"), params=motion.params, fps=np.array(motion.fps),
                  actions=np.array(motion.actions, dtype=np.str_), source=np.array(motion.source))
    if motion.betas is not None:
        arrays["betas"] = motion.betas
    np.savez_compressed(path, **arrays)
    return path


def write_synthesis_v0(path, result: RolloutResult, body, *, instruction, scene, seed, checkpoint, config, sample=0):
    """``ssomotion.synthesis.api.save_motion`` before version 2 (untagged)."""
    params = result.sample(sample)
    n = len(params)
    joints = Motion(params).joints(body).astype(np.float32)
    extra = {"samples": result.params, "lengths": result.lengths.astype(np.int64)} if result.params.shape[0] > 1 else {}
    np.savez_compressed(path, params=params, joints=joints, fps=np.int64(result.fps),
                        action=np.array(result.sample_actions[sample][:n]), task=result.sample_tasks[sample, :n].astype(np.int64),
                        instruction=np.array(instruction), scene=np.array(scene),
                        seed=np.int64(seed), checkpoint=np.array(str(checkpoint or "")),
                        body_model=np.array(body.describe()), timeouts=np.array(result.sample_timeouts[sample], np.int64),
                        round_frames=np.int64(config.round_frames), history=np.int64(config.history), **extra)  # fmt: skip
    return path


SYNTH = dict(instruction="walk to the sofa, then sit on it", scene="demo_room", seed=3, checkpoint="ckpt.pt")


# ---------------------------------------------------------------------- version 2


def test_round_trip_keeps_everything(tmp_path):
    m = clip().replace(betas=np.arange(4, dtype=np.float32) * 0.1)
    joints = np.random.default_rng(5).normal(size=(T, 22, 3)).astype(np.float32)
    meta = dict(instruction="walk east", scene="room.ply", seed=np.int64(7), task=np.arange(T), note=np.array(["a", "b"]))
    path = write_motion_file(tmp_path / "m.npz", m, joints=joints, round_frames=20, history=4, meta=meta)
    with np.load(path) as z:
        assert str(z["format"]) == FORMAT == "ssomotion.motion/2"
        assert set(z.files) == set(CORE_KEYS) | set(meta)
    f = read_motion_file(path)
    assert isinstance(f, MotionFile) and f.version == 2 and f.path == path and len(f) == T
    np.testing.assert_array_equal(f.motion.params, m.params)
    np.testing.assert_array_equal(f.motion.betas, m.betas)
    np.testing.assert_array_equal(f.joints, joints)
    assert (f.motion.fps, f.motion.actions, f.motion.source) == (30.0, m.actions, "test clip")
    assert (f.round_frames, f.history) == (20, 4) and set(f.meta) == set(meta)
    assert f.value("instruction") == "walk east" and f.value("seed") == 7 and f.value("task") == list(range(T))
    assert f.value("note") == ["a", "b"] and f.value("absent", "-") == "-"
    # what was read writes back to the same file content
    again = read_motion_file(write_motion_file(tmp_path / "again.npz", f.motion, joints=f.joints, round_frames=f.round_frames,
                                               history=f.history, meta=f.meta))  # fmt: skip
    np.testing.assert_array_equal(again.motion.params, m.params)
    assert {k: again.value(k) for k in meta} == {k: f.value(k) for k in meta}
    # a bare clip: no joints, default rounds, unlabelled
    bare = read_motion_file(write_motion_file(tmp_path / "bare.npz", Motion(m.params)))
    assert bare.joints is None and (bare.round_frames, bare.history) == (30, 5) and bare.meta == {}
    assert bare.motion.actions == ("",) * T and bare.motion.betas is None


def test_writer_refuses_what_the_format_cannot_hold(tmp_path):
    m = clip()
    for kwargs, match in [(dict(meta={"params": np.zeros(3)}), "clashes"), (dict(meta={"x": {"a": 1}}), "numbers or strings"),
                          (dict(joints=np.zeros((T, 21, 3))), "joints"), (dict(round_frames=5, history=5), "history")]:
        with pytest.raises(ValueRangeError, match=match):
            write_motion_file(tmp_path / "m.npz", m, **kwargs)
    assert list(tmp_path.iterdir()) == []


def test_writes_are_atomic(tmp_path, monkeypatch):
    path = write_motion_file(tmp_path / "m.npz", clip())
    before = path.read_bytes()

    def broken(tmp, **arrays):
        with open(tmp, "wb") as f:
            f.write(b"PK\x03\x04 half")
        raise OSError("disk full")

    monkeypatch.setattr(ssomotion.io.np, "savez_compressed", broken)
    with pytest.raises(OSError):
        write_motion_file(path, clip(T, 9))
    assert path.read_bytes() == before and [p.name for p in tmp_path.iterdir()] == ["m.npz"]


# ---------------------------------------------------------------------- the synthesis output


def test_synthesis_output_is_the_old_arrays_plus_the_tag(tmp_path, result, body):
    cfg = RolloutConfig(history=4)
    for sample in (0, 1):
        old = write_synthesis_v0(tmp_path / f"old{sample}.npz", result, body, config=cfg, sample=sample, **SYNTH)
        new = save_motion(tmp_path / f"new{sample}.npz", result, body, config=cfg, sample=sample, **SYNTH)
        with np.load(old) as a, np.load(new) as b:
            assert set(b.files) == set(a.files) | {"format", "source"}
            for k in a.files:
                np.testing.assert_array_equal(b[k], a[k], err_msg=k)
                if k != "fps":  # an int64 30 before, a float64 30.0 now (Motion's fps)
                    assert b[k].dtype == a[k].dtype, k
        for f in (read_motion_file(old), read_motion_file(new)):
            n = int(result.lengths[sample])
            np.testing.assert_array_equal(f.motion.params, result.sample(sample))
            assert f.joints.shape == (n, 22, 3) and f.motion.fps == 30.0 and (f.round_frames, f.history) == (30, 4)
            assert f.motion.actions == result.sample_actions[sample][:n]
            assert {k: f.value(k) for k in SYNTH} == SYNTH
            assert f.value("body_model") == body.describe() and f.value("timeouts") == list(result.sample_timeouts[sample])
            assert f.value("task") == result.sample_tasks[sample, :n].tolist()
            np.testing.assert_array_equal(f.meta["samples"], result.params)
            assert f.value("lengths") == result.lengths.tolist()
        assert read_motion_file(old).version == 0 and read_motion_file(new).version == 2


# ---------------------------------------------------------------------- older layouts through the one reader


def test_reads_version_1(tmp_path):
    m = clip().replace(betas=np.ones(3, np.float32))
    f = read_motion_file(write_v1(tmp_path / "v1.npz", m))
    assert f.version == 1 and f.joints is None and f.meta == {} and (f.round_frames, f.history) == (30, 5)
    np.testing.assert_array_equal(f.motion.params, m.params)
    np.testing.assert_array_equal(f.motion.betas, m.betas)
    assert (f.motion.fps, f.motion.actions, f.motion.source) == (m.fps, m.actions, m.source)
    with np.load(tmp_path / "v1.npz") as z:
        assert str(z["format"]) == FORMAT_V1


def test_reads_untagged_synthesis_outputs(tmp_path, result, body):
    """Today's synthesis output, the first one (no round_frames / history, one sample), and
    the minimal files the viewer's tests and bench write."""
    path = write_synthesis_v0(tmp_path / "s.npz", result, body, config=RolloutConfig(), **SYNTH)
    arrays = dict(np.load(path))
    for k in ("round_frames", "history", "samples", "lengths"):
        arrays.pop(k)
    np.savez_compressed(tmp_path / "first.npz", **arrays)
    f = read_motion_file(tmp_path / "first.npz")
    assert f.version == 0 and (f.round_frames, f.history) == (30, 5) and f.motion.source == "synthesis:first.npz"
    np.testing.assert_array_equal(f.motion.params, result.sample(0))
    np.testing.assert_array_equal(f.joints, arrays["joints"])
    assert f.motion.actions == result.sample_actions[0][:T] and f.value("scene") == "demo_room"
    assert set(f.meta) == {"task", "instruction", "scene", "seed", "checkpoint", "body_model", "timeouts"}
    # params only; params + float fps + one action name for the whole clip + an instruction
    p = clip().params
    np.savez(tmp_path / "bare.npz", params=p)
    bare = read_motion_file(tmp_path / "bare.npz")
    assert bare.motion.fps == 30.0 and bare.motion.actions == ("",) * T and bare.joints is None and bare.meta == {}
    np.savez(tmp_path / "walk.npz", params=p.astype(np.float64), fps=np.float64(15), action=np.array("walk"),
             instruction=np.array("walk east"))
    walk = read_motion_file(tmp_path / "walk.npz")
    assert walk.motion.fps == 15.0 and walk.motion.actions == ("",) * T and walk.value("action") == "walk"
    np.testing.assert_array_equal(walk.motion.params, p)


def test_the_viewer_reads_through_the_one_reader(tmp_path, result, body):
    old = write_synthesis_v0(tmp_path / "old.npz", result, body, config=RolloutConfig(history=4), **SYNTH)
    new = save_motion(tmp_path / "new.npz", result, body, config=RolloutConfig(history=4), **SYNTH)
    v1 = write_v1(tmp_path / "v1.npz", clip())
    for path in (old, new):
        track = load_motion(path)
        np.testing.assert_array_equal(track.params, result.sample(0))
        assert track.joints.shape == (T, 22, 3) and (track.round_frames, track.history) == (30, 4) and track.source == path
        assert track.meta["instruction"] == SYNTH["instruction"] and track.meta["task"] == result.sample_tasks[0, :T].tolist()
        assert track.frame_action(0) == "walk" and track.frame_action(T - 1) == "sit"
    track = load_motion(v1)
    assert track.joints is None and track.frame_action(T - 1) == "sit" and track.fps == 30.0


# ---------------------------------------------------------------------- bad input: one line naming the file


def _write(path, case, m):
    p = m.params
    tag = {"format": np.array(FORMAT)}
    cases = {
        "text": lambda: path.write_text("hello\n"),
        "zip": lambda: path.write_bytes(b"PK\x03\x04 this is not a zip archive" * 10),
        "foreign": lambda: np.savez(path, foo=np.zeros(3)),
        "amass": lambda: np.savez(path, poses=np.zeros((3, 165)), trans=np.zeros((3, 3))),
        "newer": lambda: np.savez(path, format=np.array("ssomotion.motion/3"), params=p, fps=30.0),
        "other_tag": lambda: np.savez(path, format=np.array("ssomotion.checkpoint/1"), params=p),
        "no_params": lambda: np.savez(path, **tag, fps=30.0),
        "no_fps": lambda: np.savez(path, **tag, params=p),
        "v1_no_actions": lambda: np.savez(path, format=np.array(FORMAT_V1), params=p, fps=30.0),
        "shape": lambda: np.savez(path, params=np.zeros((4, 66))),
        "empty": lambda: np.savez(path, params=np.zeros((0, 69))),
        "strings": lambda: np.savez(path, params=np.full((2, 69), "x")),
        "nan": lambda: np.savez(path, params=np.where(np.arange(69) == 5, np.nan, p)),
        "fps": lambda: np.savez(path, params=p, fps=np.float64(-1)),
        "joints": lambda: np.savez(path, params=p, joints=np.zeros((T, 21, 3))),
        "rounds": lambda: np.savez(path, params=p, round_frames=np.int64(5), history=np.int64(5)),
        "round_float": lambda: np.savez(path, params=p, history=np.float64(2.5)),
        "labels": lambda: np.savez(path, **tag, params=p, fps=30.0, action=np.array(["dance"] * T)),
        "betas": lambda: np.savez(path, **tag, params=p, fps=30.0, betas=np.zeros((2, 3))),
    }
    cases[case]()


EXPECT = {
    "missing": "no such motion file", "text": FORMAT, "zip": "unreadable", "foreign": "not a motion file",
    "amass": "AMASS", "newer": "newer", "other_tag": "not a motion file", "no_params": "lacks params",
    "no_fps": "lacks fps", "v1_no_actions": "lacks actions", "shape": "(T, 69)", "empty": "(T, 69)",
    "strings": "numbers", "nan": "NaN", "fps": "'fps' must be one positive number", "joints": "'joints' must be",
    "rounds": "'round_frames' must be", "round_float": "'history' must be one integer", "labels": "dance",
    "betas": "'betas'",
}  # fmt: skip


@pytest.mark.parametrize("case", sorted(EXPECT))
def test_bad_input_is_one_line_naming_the_file(tmp_path, case):
    path = tmp_path / "in.npz"
    if case != "missing":
        _write(path, case, clip())
    with pytest.raises(InputFileError) as e:
        read_motion_file(path)
    msg = str(e.value)
    assert msg.startswith(f"{path}: ") and "\n" not in msg and EXPECT[case] in msg, msg
    if case in ("text", "foreign"):
        assert FORMAT in msg and "(T, 69)" in msg
