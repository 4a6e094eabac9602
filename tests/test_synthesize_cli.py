"""``ssomotion synthesize`` (and the demo's synthesis) end to end: the command form, the
motion file, bad input (exit 2, one line, nothing written), Ctrl-C."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from ssomotion.cli import build_parser, main
from ssomotion.commands.synthesize import resolve_inputs
from ssomotion.errors import InputFileError
from ssomotion.model.checkpoint import read_checkpoint, save_checkpoint
from ssomotion.scene.rooms import demo_room
from ssomotion.synthesis import api
from ssomotion.synthesis.events import DenoiseStepEvent, RoundStarted
from ssomotion.synthesis.rollout import RolloutConfig

FAST = ["--steps", "1", "--no-guidance"]


@pytest.fixture(scope="module")
def ckpt(tiny_ckpt) -> Path:
    return tiny_ckpt


@pytest.fixture(scope="module")
def foreign_ckpt(ckpt, tmp_path_factory) -> Path:
    """The tiny checkpoint, claiming a CLIP table over another vocabulary."""
    ck = read_checkpoint(ckpt)
    table = {**ck.table, "encoder": "clip", "vocabulary": "nyu40", "vocabulary_hash": "0123456789abcdef"}
    return save_checkpoint(tmp_path_factory.mktemp("foreign") / "clip_nyu40.pt", dataclasses.replace(ck, table=table, path=None))


def _args(*argv: str):
    return build_parser().parse_args(["synthesize", *argv])


def _nothing_written(folder: Path) -> bool:
    return not any(folder.iterdir())


# --------------------------------------------------------------------------- the command form
def test_new_form_and_old_aliases_parse_the_same():
    new = _args("room.ply", "--instruction", "walk to the sofa", "--start", "1", "-2.5", "--heading", "90",
                "--body-model", "D", "--video", "v.mp4")
    old = _args("walk to the sofa", "--scene", "room.ply", "--start", "1", "-2.5", "90", "--smplx-dir", "D", "--mp4", "v.mp4")
    assert resolve_inputs(new) == resolve_inputs(old) == ("walk to the sofa", "room.ply", (1.0, -2.5), 90.0)
    assert new.body_model == old.body_model == "D" and new.video == old.video == Path("v.mp4")
    # SCENE may come after the options; no scene: the demo room; the old positional instruction alone
    assert resolve_inputs(_args("-i", "sit on it", "-o", "m.npz", "room.ply"))[:2] == ("sit on it", "room.ply")
    assert resolve_inputs(_args("--instruction", "walk to 1 2")) == ("walk to 1 2", None, None, None)
    assert resolve_inputs(_args("walk to 1 2", "--start", "0", "0")) == ("walk to 1 2", None, (0.0, 0.0), None)
    assert resolve_inputs(_args("-i", "walk to 1 2", "--heading", "-45")) == ("walk to 1 2", None, None, -45.0)


@pytest.mark.parametrize("argv, match", [
    (["room.ply"], "no instruction; give one with --instruction"),
    (["-i", "walk to 1 2", "--start", "1"], "--start 1: expected X Y"),
    (["-i", "walk to 1 2", "--start", "1", "2", "3", "4"], "expected X Y"),
    (["-i", "walk to 1 2", "--start", "1", "nan"], "expected X Y"),
    (["-i", "walk to 1 2", "--start", "1", "2", "90", "--heading", "0"], "heading given twice"),
    (["a.ply", "-i", "walk to 1 2", "--scene", "b.ply"], "two scenes given"),
])
def test_bad_arguments_are_one_line_errors(argv, match, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    assert main(["synthesize", *argv, "-o", str(out / "m.npz")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("ssomotion synthesize: error: ") and match in err and "\n" not in err
    assert _nothing_written(out)


@pytest.mark.slow
def test_synthesize_writes_the_motion_and_moves_a_start_out_of_furniture(ckpt, tmp_path, capsys):
    """No SCENE: the demo room. A start inside the sofa is moved (warning), synthesis goes on."""
    sofa = next(o for o in demo_room().objects if o.category == "sofa")
    cx, cy = (float(v) for v in sofa.bbox.mean(0)[:2])
    out = tmp_path / "motion.npz"
    rc = main(["synthesize", "--instruction", "walk to 0.5 0.4", "--start", f"{cx}", f"{cy}", "--heading", "30",
               "--seed", "3", *FAST, "--checkpoint", str(ckpt), "-o", str(out)])
    assert rc == 0
    cap = capsys.readouterr()
    warning = [ln for ln in cap.err.splitlines() if ln.startswith("warning: ")]
    assert len(warning) == 1 and "inside furniture" in warning[0] and "nearest free spot" in warning[0]
    assert "round 0 (walk)" in cap.err  # the per-round progress bar
    assert f"wrote {out}" in cap.out
    with np.load(out) as z:
        assert {"params", "joints", "fps", "action", "task", "instruction", "scene", "seed", "checkpoint",
                "round_frames", "history"} <= set(z.files)
        t = z["params"].shape[0]
        assert z["params"].shape == (t, 69) and z["joints"].shape == (t, 22, 3) and z["task"].shape == (t,)
        assert int(z["round_frames"]) == 30 and int(z["history"]) == 5 and (t - 5) % 25 == 0
        assert str(z["scene"]) == "demo_room" and str(z["instruction"]) == "walk to 0.5 0.4" and int(z["seed"]) == 3
        assert Path(str(z["checkpoint"])) == ckpt and int(z["fps"]) == 30
        start = z["joints"][0, 0, :2]
    assert np.linalg.norm(start - [cx, cy]) > 0.2  # not inside the sofa
    assert sorted(p.name for p in tmp_path.iterdir()) == ["motion.npz"]  # no temporary left over


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("case, instruction, expected", [
    ("unparseable", "walk to the sofa, then fly over the moon",
     'could not understand "fly over the moon" in "walk to the sofa, then fly over the moon": understood [walk -> sofa]; '
     "expected an action (walk / go, sit, lie, stand up)"),
    ("unknown object", "walk to the piano, then sit on it",
     "demo_room has no 'piano'; it has armchair (#3, #4), bed (#6), cabinet (#7), chair (#9, #10, #11, #12)"),
    ("unreachable", "walk to 40 0", "goal (40.00, 0.00) is unreachable"),
    ("missing checkpoint", "walk to 0.5 0.4", "nope.pt: no such checkpoint"),
    ("label table", "walk to 0.5 0.4", "clip_nyu40.pt: label table does not match the scene's"),
])
@pytest.mark.slow
def test_bad_input_exits_2_with_one_line_and_writes_nothing(case, instruction, expected, ckpt, foreign_ckpt, tmp_path, capsys):
    checkpoint = {"missing checkpoint": tmp_path / "nope.pt", "label table": foreign_ckpt}.get(case, ckpt)
    out = tmp_path / "out"
    out.mkdir()
    rc = main(["synthesize", "--instruction", instruction, *FAST, "--checkpoint", str(checkpoint),
               "-o", str(out / "m.npz"), "--video", str(out / "m.mp4")])
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and err.startswith("ssomotion synthesize: error: ") and expected in err
    assert _nothing_written(out)


def _nook() -> "Scene":
    """A chair with its back to the wall, closed in by cabinets 0.3 m from its sides and front."""
    from ssomotion.scene.furniture import build_furniture, place
    from ssomotion.scene.rooms import DEMO_WALL_HEIGHT, furnished_room

    cabinet = lambda x, y, yaw, i: place(build_furniture("cabinet", np.random.default_rng(1)), x, y, yaw, instance=i)  # noqa: E731
    chair = place(build_furniture("chair", np.random.default_rng(12)), 0.0, 0.0, 0.0, instance=1)  # faces +y
    (hx, hy), (cx, cy) = np.abs(chair.footprint).max(0), np.abs(cabinet(0, 0, 0, 9).footprint).max(0)
    gap = 0.3
    pieces = [chair, cabinet(-hx - gap - cy, 0.2, np.pi / 2, 2), cabinet(hx + gap + cy, 0.2, np.pi / 2, 3),
              cabinet(0.0, hy + gap + cy, 0.0, 4)]
    return furnished_room("nook", pieces, (-2.5, -hy - 0.02), (2.5, 2.5), DEMO_WALL_HEIGHT, source="test: a closed-in chair")


@pytest.mark.slow
def test_a_boxed_in_seat_is_a_one_line_error_not_a_motion_through_the_wall(ckpt, tmp_path, capsys):
    """No standing spot in front of the chair has room for a body and a clear way to it, so
    the sit is refused, naming the chair (the planner used to take the walkable cell nearest
    its first candidate, outside the cabinets, and walk the body through them)."""
    from ssomotion.scene.loaders import save_scene

    scene = save_scene(_nook(), tmp_path / "nook.ply")
    out = tmp_path / "out"
    out.mkdir()
    rc = main(["synthesize", str(scene), "--instruction", "sit on the chair", "--start", "2", "2", "0", *FAST,
               "--checkpoint", str(ckpt), "-o", str(out / "m.npz")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "\n" not in err, err
    assert "cannot sit on chair #1: no standing spot 0.35-1 m in front of the seat" in err and "box it in" in err
    assert _nothing_written(out)


def test_label_table_mismatch_names_both_tables(foreign_ckpt):
    with pytest.raises(InputFileError) as e:
        api.Synthesizer(foreign_ckpt)
    msg = str(e.value)
    assert "vocabulary, encoder differ" in msg
    assert "trained with the clip 384-d table over vocabulary 'nyu40' (hash 0123456789abcdef)" in msg
    assert "scene semantic maps carry 'global' vocabulary ids" in msg and "minilm 384-d table global_minilm" in msg


@pytest.mark.slow
def test_label_table_is_checked_again_when_synthesising(ckpt):
    """A model whose recorded table was changed after loading is refused at the rollout."""
    synth = api.Synthesizer(ckpt)
    ctx = synth.prepare(None)
    synth.ckpt = dataclasses.replace(synth.ckpt, table={**synth.ckpt.table, "embeddings_sha256": "0" * 64})
    with pytest.raises(InputFileError, match=r"label table does not match the scene's \(embeddings differ\)"):
        synth.rollout(ctx, "walk to 0.5 0.4", None, RolloutConfig(steps=1))


# --------------------------------------------------------------------------- Ctrl-C
class _Interrupted:
    """A stand-in rollout: one round, interrupted in its second denoising step."""

    config = RolloutConfig(steps=4)
    plan = ()
    closed = False

    def __iter__(self):
        try:
            yield RoundStarted(0, 0, "walk", None, None)
            yield DenoiseStepEvent(0, 0, 4, 999, None, None, None)
            raise KeyboardInterrupt
        finally:
            type(self).closed = True


def test_run_rollout_stops_cleanly_on_ctrl_c(capsys):
    with pytest.raises(KeyboardInterrupt):
        api.run_rollout(_Interrupted())
    assert _Interrupted.closed
    assert "interrupted after 0 finished rounds (0 frames); nothing written" in capsys.readouterr().err


@pytest.mark.slow
def test_ctrl_c_exits_130_and_writes_nothing(ckpt, tmp_path, monkeypatch, capsys):
    def interrupted(rollout, **_):
        raise KeyboardInterrupt

    monkeypatch.setattr(api, "run_rollout", interrupted)
    assert main(["synthesize", "-i", "walk to 0.5 0.4", *FAST, "--checkpoint", str(ckpt), "-o", str(tmp_path / "m.npz")]) == 130
    assert "ssomotion synthesize: interrupted" in capsys.readouterr().err
    assert _nothing_written(tmp_path)


# --------------------------------------------------------------------------- the demo shares the loop
@pytest.mark.slow
def test_demo_synthesis_uses_the_shared_rollout_loop(ckpt, tmp_path, monkeypatch, capsys):
    import ssomotion.synthesis.video as video

    monkeypatch.setattr(api, "DEFAULT_CHECKPOINT", ckpt)
    calls = []
    real = api.run_rollout
    monkeypatch.setattr(api, "run_rollout", lambda ro, **kw: calls.append(ro) or real(ro, **kw))
    # software rendering of the mp4 takes half a minute here; tests/test_rollout.py covers the renderer
    monkeypatch.setattr(video, "render_motion_video", lambda ctx, params, body, path, **kw: Path(path).write_bytes(b"mp4") and Path(path))
    assert main(["demo", "--out", str(tmp_path), "--no-view", "--steps", "1", "--instruction", "walk to -0.1 -0.2"]) == 0
    assert len(calls) == 1 and "round 0 (walk)" in capsys.readouterr().err
    with np.load(tmp_path / "demo_motion.npz") as z:
        assert int(z["round_frames"]) == 30 and int(z["history"]) == 5 and str(z["scene"]) == "demo_room"
    assert (tmp_path / "demo_motion.mp4").stat().st_size > 0
