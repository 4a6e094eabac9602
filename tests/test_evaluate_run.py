"""``ssomotion evaluate``: benchmark runs with a tiny random checkpoint, the straight-line
baseline's metrics on hand-built episodes, aggregation and bad input."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from ssomotion.cli import main
from ssomotion.evaluation import baselines
from ssomotion.evaluation.episodes import LocomotionEpisode
from ssomotion.evaluation.jobs import locomotion_job, prepare_scene_object
from ssomotion.evaluation.metrics import DEFAULT_METRICS
from ssomotion.evaluation.records import SampleLog, aggregate_logs
from ssomotion.evaluation.reference import TASK_METRICS
from ssomotion.evaluation.scenes import SceneSpec
from ssomotion.evaluation.scoring import Sample, Scored
from ssomotion.evaluation.systems import ABLATIONS, FULL_MODEL, EvalConfig, sample_seed
from ssomotion.model.checkpoint import Checkpoint, save_checkpoint, table_info
from ssomotion.model.config import PRESETS, DiffusionConfig, ModelConfig, replace
from ssomotion.model.denoiser import SSOMotionModel
from ssomotion.semantics.table import default_table
from ssomotion.synthesis.api import Synthesizer
from ssomotion.synthesis.config import DEFAULT_TIMING
from ssomotion.synthesis.rollout import RolloutConfig

SMOKE = ["--episodes", "1", "--samples", "2", "--steps", "2", "--extra-rounds", "0", "--quiet"]
ABLATION_NAMES = [s.name for s in ABLATIONS]



def write_tiny_checkpoint(path: Path, control_weights: bool = False) -> Path:
    """A random control-stage checkpoint of a 2-layer, 64-wide model. With
    ``control_weights`` the zero-initialised layers (the control branch's outputs, the
    scene encoder's per-plane linears) get random weights, so switching the branch (or its
    semantic input) off changes the samples."""
    table = default_table()
    cfg = ModelConfig(denoiser=replace(PRESETS["small"], latent=64, ff=128, layers=2), preset="tiny", control=True)
    torch.manual_seed(0)
    model = SSOMotionModel(cfg, torch.tensor(np.array(table.embeddings)))
    if control_weights:
        with torch.no_grad():
            for p in model.parameters():
                if p.dim() > 1 and not p.any():
                    p.normal_(0, 0.05)
    save_checkpoint(path, Checkpoint(stage="control", step=1, model_cfg=cfg, diffusion_cfg=DiffusionConfig(), table=table_info(table),
                                     body_model="built-in mannequin (not SMPL-X)", model_state=model.state_dict()))
    return path


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory) -> Path:
    return write_tiny_checkpoint(tmp_path_factory.mktemp("ckpt") / "tiny.pt")


@pytest.fixture(scope="module")
def synth(checkpoint) -> Synthesizer:
    return Synthesizer(checkpoint)


def _is_png(path: Path) -> bool:
    return path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# --------------------------------------------------------------------------- full runs
@pytest.mark.slow
def test_locomotion_with_ablations_writes_the_report(checkpoint, tmp_path, capsys):
    out = tmp_path / "loco"
    assert main(["evaluate", "locomotion", "--checkpoint", str(checkpoint), "--ablations", *SMOKE, "--out", str(out)]) == 0
    res = json.loads((out / "results.json").read_text())
    assert res["format"] == "ssomotion-results-1" and set(res["benchmark"]["digests"]) == {"locomotion"}
    assert set(TASK_METRICS["locomotion"]) <= set(res["locomotion"]) and "sit" not in res
    assert res["aggregation"] == {"locomotion": "best"}  # --report both: best in the main table, [mean] rows besides
    assert res["samples"]["locomotion"]["episodes"] == 1 and res["samples"]["locomotion"]["samples"] == 2
    assert "contact + pene" in res["samples"]["locomotion"]["selection"]
    expected = ABLATION_NAMES + [f"{n} [mean]" for n in [FULL_MODEL.name] + ABLATION_NAMES[:-1]]  # baseline: no twin
    assert sorted(res["ablations"]) == sorted(expected)
    for name, block in res["ablations"].items():
        assert block["aggregation"]["locomotion"] == ("mean" if name.endswith("[mean]") else "best")
        assert all(block["locomotion"][k] is not None for k in TASK_METRICS["locomotion"])
    assert res["ablations"]["straight_line"]["samples"]["locomotion"]["samples"] == 1  # deterministic: one per episode
    assert res["ablations"]["straight_line"]["locomotion"]["min_dist"] < 1e-6
    assert "best of the samples" in res["meta"]["aggregation"] and res["meta"]["report"] == "both"

    md = (out / "results.md").read_text()
    assert "| SSOMotion | paper" in md and "| DIMOS | paper" in md and "| ours | this run (best" in md
    assert "ours: no_control [mean]" in md and "quoted from the paper" in md
    assert "| ours [mean] | this run (mean" in md and "ours: ours" not in md  # the full model's mean row is no ablation
    plots = sorted((out / "plots").glob("*.png"))
    assert {p.name for p in plots} >= {"bars_locomotion_min_dist.png", "bars_locomotion_time.png",
                                       "loco_locomotion_cluttered_90000_00.png"}
    assert all(_is_png(p) for p in plots)

    samples = json.loads((out / "samples.json").read_text())["locomotion"]
    # same seeds for every system: a random checkpoint's control branch is a no-op (zero
    # outputs), so the base model and the zeroed semantics give exactly the full model's samples
    assert samples["no_control"] == samples["ours"] and samples["no_semantics"] == samples["ours"]
    assert samples["no_guidance"] != samples["ours"]
    assert not list(tmp_path.glob(".loco.*"))  # the staging folder is gone
    assert "wrote" in capsys.readouterr().out


@pytest.mark.slow
def test_interaction_one_episode_each(checkpoint, tmp_path):
    out = tmp_path / "inter"
    assert main(["evaluate", "interaction", "--checkpoint", str(checkpoint), "--report", "mean", *SMOKE, "--out", str(out)]) == 0
    res = json.loads((out / "results.json").read_text())
    assert res["aggregation"] == {"sit": "mean", "lie": "mean"} and res["ablations"] == {}
    for task in ("sit", "lie"):
        m = res[task]
        assert set(TASK_METRICS[task]) <= set(m) and m["time"] > 0 and 0 <= m["pene_mean"] <= m["pene_max"]
        assert res["samples"][task] == {"episodes": 1, "samples": 2}
    md = (out / "results.md").read_text()
    assert "## Interaction: sit" in md and "## Interaction: lie" in md and "| SSOMotion | paper" in md
    assert all(_is_png(p) for p in (out / "plots").glob("bars_sit_*.png"))


@pytest.mark.slow
def test_prediction_on_a_small_corpus(tmp_path):
    from ssomotion.data.corpus import BuildConfig, build_corpus

    corpus = tmp_path / "corpus"
    build_corpus(BuildConfig(out=corpus, synthetic=6, paired=12, use_shipped=False, bvh=[], test_fraction=0.5, progress=False))
    ckpt = write_tiny_checkpoint(tmp_path / "ctrl.pt", control_weights=True)
    out = tmp_path / "pred"
    assert main(["evaluate", "prediction", "--checkpoint", str(ckpt), "--corpus", str(corpus), "--ablations", *SMOKE,
                 "--out", str(out)]) == 0
    res = json.loads((out / "results.json").read_text())
    assert res["aggregation"] == {"prediction": "mean"}  # no best-of-k rule for prediction
    assert set(TASK_METRICS["prediction"]) <= set(res["prediction"]) and res["prediction"]["mpjpe"] > 0
    assert sorted(res["ablations"]) == sorted(ABLATION_NAMES)  # prediction has no [mean] twin
    samples = json.loads((out / "samples.json").read_text())["prediction"]
    assert samples["no_control"] != samples["ours"] and samples["no_semantics"] != samples["ours"]
    assert (out / "plots" / "bars_prediction_mpjpe.png").is_file()


# --------------------------------------------------------------------------- baselines
@pytest.mark.slow
def test_straight_line_locomotion_metrics(synth):
    """A hand-built episode on open floor: the baseline reaches the goal (min_dist 0), takes
    length / speed seconds, stays on walkable floor and slides its feet at the walk speed."""
    spec = SceneSpec("single_object", seed=1, category="stool", yaw=0.0)
    ctx = prepare_scene_object(spec.build(), synth.body)
    start, goal = (-2.0, -2.0), (-2.0, 1.5)
    episode = LocomotionEpisode("hand/00", spec, start, 0.3, goal)
    job = locomotion_job(synth, ctx, episode, DEFAULT_METRICS)
    params = job.baseline()
    m = job.score(Sample(params)).metrics
    length, speed = 3.5, DEFAULT_TIMING.speed("walk")
    assert m["min_dist"] < 1e-6 and m["last_dist"] < 1e-6 and m["success"] == 1.0
    assert m["time"] == pytest.approx(length / speed, abs=0.5 / 30)
    assert m["pene"] == 1.0 and m["pene_all"] == 1.0
    foot_speed = length / ((len(params) - 1) / 30)  # a rigid slide: every foot moves at the body's speed
    assert m["contact"] == pytest.approx(math.exp(-(foot_speed - 0.075)), rel=1e-4)


@pytest.mark.slow
def test_a_systems_samples_are_one_batched_call_that_matches_single_sample_calls(synth):
    """``synthesize(config)`` rolls all K samples of ``config`` out in one batched call;
    sample k is what the one-seed call gives for seed k (each sample its own length) -- for a
    rollout job and for a prediction round."""
    from ssomotion.evaluation.jobs import PredictionJob, Room
    from ssomotion.evaluation.systems import seeded
    from ssomotion.model.guidance import body_points
    from ssomotion.train.synthetic import random_batch

    spec = SceneSpec("single_object", seed=1, category="stool", yaw=0.0)
    ctx = prepare_scene_object(spec.build(), synth.body)
    job = locomotion_job(synth, ctx, LocomotionEpisode("hand/00", spec, (-2.0, -2.0), 0.3, (-2.0, -0.5)), DEFAULT_METRICS)
    seeds = [sample_seed(0, 0, k) for k in range(3)]
    # the foot lock is off: the model's batched and single-sample GEMMs differ by ~1e-6 on
    # some CPUs and the lock's 80-step Adam fit turns that into up to 3e-3 rad of a leg
    # angle (measured on this project's 2-core machines, 2026-12-24); its own batch-equals-alone
    # property on equal inputs is tested in test_synthesis_footlock
    base = RolloutConfig(steps=2, extra_rounds=1, guidance=False, walk_tolerance=0.8, foot_lock=False)
    config = FULL_MODEL.rollout_config(base, seeds)
    assert config.num_samples == 3 and config.sample_seeds == tuple(seeds) and config.seed == seeds[0]
    together = [s.params for s in job.synthesize(config)]
    assert len(together) == 3 and len({p.shape for p in together}) > 1  # the loose tolerance: some stop early
    for seed, params in zip(seeds, together):
        (alone,) = job.synthesize(seeded(base, [seed]))
        assert params.shape == alone.params.shape
        np.testing.assert_allclose(params, alone.params, atol=1e-3)

    item = {k: v[0].numpy() for k, v in random_batch(1, seed=3).items()}
    pred = PredictionJob(synth, item, Room(None, None, 0.0), (np.eye(3), np.zeros(3)), 2, 30, body_points(synth.body))
    config = RolloutConfig(steps=3, guidance=True)
    together = [s.params for s in pred.synthesize(seeded(config, seeds))]
    assert len(together) == 3 and all(p.shape == (30, 69) for p in together)
    for seed, params in zip(seeds, together):
        np.testing.assert_allclose(params, pred.synthesize(seeded(config, [seed]))[0].params, atol=1e-4)
    assert not np.allclose(together[0], together[1])


def test_straight_interaction_interpolates_to_the_target():
    a = np.zeros(69, np.float32)
    b = np.zeros(69, np.float32)
    b[0], b[66:] = 1.0, (1.0, 2.0, -0.5)
    p = baselines.interpolate_poses(a, b, 11, hold=4)
    assert p.shape == (15, 69)
    np.testing.assert_allclose(p[0], a, atol=1e-6)
    np.testing.assert_allclose(p[10:], np.repeat(b[None], 5, 0), atol=1e-6)
    np.testing.assert_allclose(p[5, 66:], b[66:] / 2, atol=1e-6)
    np.testing.assert_allclose(p[5, 0], 0.5, atol=1e-6)  # slerp about one axis: half the angle


# --------------------------------------------------------------------------- pieces
def test_aggregation_modes_and_names():
    def log(values: list[float]) -> SampleLog:
        out = SampleLog()
        for v in values:
            out.add("e0", Scored({"contact": v, "pene": 0.5, "min_dist": v, "success": 1.0, "time": 1.0}, np.zeros((2, 2))))
        return out

    systems = (FULL_MODEL, ABLATIONS[0], ABLATIONS[-1])
    logs = {"locomotion": {"ours": log([0.2, 0.8]), "no_control": log([0.4, 0.6]), "straight_line": log([0.3])}}
    main_, abl = aggregate_logs(logs, systems, "both")
    assert main_["locomotion"]["aggregation"] == "best" and main_["locomotion"]["metrics"]["contact"] == 0.8
    assert abl["ours [mean]"]["locomotion"]["metrics"]["contact"] == pytest.approx(0.5)
    assert set(abl) == {"ours [mean]", "no_control", "no_control [mean]", "straight_line"}
    main_, abl = aggregate_logs(logs, systems, "mean")
    assert main_["locomotion"]["aggregation"] == "mean" and set(abl) == {"no_control", "straight_line"}


def test_ablation_switches_and_seeds():
    base = RolloutConfig(steps=7, extra_rounds=1)
    configs = {s.name: s.rollout_config(base, 5) for s in ABLATIONS if not s.is_baseline}
    assert not configs["no_control"].use_control and configs["no_control"].semantics and configs["no_control"].guidance
    assert not configs["no_semantics"].semantics and configs["no_semantics"].use_control
    assert not configs["no_guidance"].guidance and configs["no_guidance"].foot_lock
    assert not configs["no_foot_lock"].foot_lock and configs["no_foot_lock"].guidance and configs["no_foot_lock"].use_control
    assert all(c.steps == 7 and c.extra_rounds == 1 and c.seed == 5 and c.num_samples == 1 for c in configs.values())
    three = ABLATIONS[0].rollout_config(base, [5, 6, 7])
    assert three.num_samples == 3 and three.seeds == (5, 6, 7) and not three.use_control
    assert ABLATIONS[-1].is_baseline
    assert sample_seed(0, 3, 1) == sample_seed(0, 3, 1) != sample_seed(0, 3, 2)
    assert EvalConfig(tasks=("prediction",)).corpus is None  # None: the built-in corpus (with_corpus)


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("case", ["missing checkpoint", "bad corpus", "unknown benchmark", "bad report"])
def test_bad_input_is_one_line_exit_2_and_no_output(case, checkpoint, tmp_path, capsys):
    out = tmp_path / "out"
    args = {
        "missing checkpoint": ["locomotion", "--checkpoint", str(tmp_path / "nope.pt")],
        "bad corpus": ["prediction", "--checkpoint", str(checkpoint), "--corpus", str(tmp_path / "no_corpus")],
        "unknown benchmark": ["dancing", "--checkpoint", str(checkpoint)],
        "bad report": ["locomotion", "--checkpoint", str(checkpoint), "--report", "median"],
    }[case]
    assert main(["evaluate", *args, *SMOKE, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("ssomotion evaluate: error:")
    assert not out.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_evaluate_on_a_scene_file_with_and_without_instances(checkpoint, tmp_path, capsys):
    """`evaluate all --scene FILE`: walks on the scene's walkable map and sits / lie-downs on
    its seats, from a scene file; with its object annotations stripped, the seats come from
    its SSO (the planner's objects and surfaces, with their outline) and are still planned and
    scored (an SSO object and the labelled faces in its box)."""
    import dataclasses

    from ssomotion.scene.loaders import save_scene
    from ssomotion.scene.rooms import demo_room

    scene = demo_room()
    files = {"annotated": save_scene(scene, tmp_path / "room.ply"),
             "labels_only": save_scene(dataclasses.replace(scene, objects=(), name="bare_room"), tmp_path / "bare_room.ply")}
    for kind, path in files.items():
        out = tmp_path / kind
        assert main(["evaluate", "all", "--scene", str(path), "--checkpoint", str(checkpoint), "--report", "mean",
                     "--pairs", "2", *SMOKE, "--out", str(out)]) == 0
        res = json.loads((out / "results.json").read_text())
        assert set(res["samples"]) == {"locomotion", "sit", "lie"} and "prediction" not in res
        for task in ("locomotion", "sit", "lie"):
            assert res["samples"][task] == {"episodes": 1, "samples": 2}, (kind, task)  # none skipped
        assert np.isfinite(res["sit"]["pene_mean"]) and res["sit"]["pene_mean"] >= 0
        # the seat polygon is the annotated one, or the planner's surface found in the SSO
        # (evaluation.scenes.find_seats): surface_dist is scored either way
        assert np.isfinite(res["sit"]["surface_dist"]) and res["sit"]["surface_dist"] >= 0, kind
        assert 0 <= res["locomotion"]["pene"] <= 1
    # a scene with nothing to sit on is one clear error for the interaction benchmark
    empty = save_scene(dataclasses.replace(scene, objects=(), labels=np.where(np.isin(scene.vertex_labels(), [
        scene.vocabulary.id_of(n) for n in ("sofa", "chair", "bed")]), scene.vocabulary.id_of("cabinet"),
        scene.vertex_labels()), face_labels=None, name="no_seats"), tmp_path / "no_seats.ply")
    capsys.readouterr()
    assert main(["evaluate", "interaction", "--scene", str(empty), "--checkpoint", str(checkpoint), *SMOKE,
                 "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert "no_seats.ply: no sit / lie episodes" in err and len(err.splitlines()) == 1 and not (tmp_path / "x").exists()


# --------------------------------------------------------------------------- out of the box
@pytest.mark.slow
def test_evaluate_all_works_without_a_corpus(tmp_path, monkeypatch, capsys):
    """A fresh clone: `evaluate all` with the shipped checkpoint and no --corpus builds the
    built-in corpus into $SSOMOTION_CACHE/corpus once, predicts its test windows, and a
    second request finds it built."""
    from ssomotion.data.corpus import MANIFEST
    from ssomotion.data.dataset import MotionCorpus
    from ssomotion.evaluation.builtin_corpus import BUILD, builtin_corpus_dir, ensure_builtin_corpus
    from ssomotion.evaluation.benchmarks import with_corpus

    monkeypatch.setenv("SSOMOTION_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "out"
    assert main(["evaluate", "all", "--episodes", "1", "--samples", "1", "--steps", "1", "--extra-rounds", "0",
                 "--quiet", "--out", str(out)]) == 0
    built = builtin_corpus_dir()
    assert built.parent == tmp_path / "cache" / "corpus" and (built / MANIFEST).is_file()
    assert [p.name for p in built.parent.iterdir()] == [built.name]  # no temporary left over
    assert len(MotionCorpus(built, split="test")) == round(BUILD["paired"] * BUILD["test_fraction"])
    res = json.loads((out / "results.json").read_text())
    assert {"locomotion", "sit", "lie", "prediction"} <= set(res)
    assert math.isfinite(res["prediction"]["mpjpe"]) and res["samples"]["prediction"]["episodes"] == 1
    stamp = (built / MANIFEST).stat().st_mtime_ns
    assert ensure_builtin_corpus() == built and (built / MANIFEST).stat().st_mtime_ns == stamp  # built once
    # --cache-dir / with_corpus(cache=...) moves it; an explicit corpus is kept
    assert with_corpus(EvalConfig(tasks=("prediction",), corpus=built), tmp_path / "elsewhere").corpus == built
    assert not (tmp_path / "elsewhere").exists()
    assert with_corpus(EvalConfig(tasks=("locomotion",))).corpus is None
