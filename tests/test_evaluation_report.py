"""Report writers on fake results: structure, the paper's rows, non-blank plots."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from ssomotion.errors import ValueRangeError
from ssomotion.evaluation.episodes import LocomotionConfig, locomotion_episodes
from ssomotion.evaluation.metrics import INTERACTION_SELECTION, LOCOMOTION_SELECTION, aggregate
from ssomotion.evaluation.reference import PAPER_NOTE, PAPER_ROWS, TASK_METRICS, paper_value
from ssomotion.evaluation.report import (
    RESULTS_FORMAT,
    build_results,
    plot_locomotion_maps,
    results_markdown,
    validate_results,
    write_report,
)


def fake_block(scale: float = 1.0) -> dict:
    """{task: aggregate(...)} with made-up samples (2 episodes x 3 samples)."""
    rng = np.random.default_rng(int(scale * 10))
    ids = ["e0"] * 3 + ["e1"] * 3
    loco = [{"min_dist": scale * rng.uniform(0, 0.3), "last_dist": 0.3, "success": 1.0, "contact": rng.uniform(0.7, 1.0),
             "pene": rng.uniform(0.9, 1.0), "pene_all": 0.5, "time": 3.5 * scale} for _ in ids]
    inter = [{"time": 3.0 * scale, "pene_mean": rng.uniform(1, 3), "pene_max": rng.uniform(5, 9), "contact": 0.9} for _ in ids]
    pred = [{"mpjpe": 0.1 * scale, "mpvpe": 0.12 * scale, "goal_dist": 0.05} for _ in ids]
    return {
        "locomotion": aggregate(loco, ids, "best", LOCOMOTION_SELECTION),
        "sit": aggregate(inter, ids, "best", INTERACTION_SELECTION),
        "lie": aggregate(inter, ids, "best", INTERACTION_SELECTION),
        "prediction": aggregate(pred, ids, "mean"),
    }


@pytest.fixture(scope="module")
def results():
    loco = locomotion_episodes(room_seeds=(90_000,), config=LocomotionConfig(pairs_per_room=2))
    return build_results(fake_block(), {"no_semantics": fake_block(1.3), "no_guidance": fake_block(1.6)},
                         episode_sets={"locomotion": loco}, meta={"checkpoint": "fake.pt"})


def test_results_structure(results):
    assert results["format"] == RESULTS_FORMAT
    for task, names in TASK_METRICS.items():
        assert set(names) <= set(results[task]) and all(isinstance(results[task][k], float) for k in names)
    assert set(results["locomotion"]) >= {"min_dist", "success", "contact", "pene", "time"}
    assert results["aggregation"] == {"locomotion": "best", "sit": "best", "lie": "best", "prediction": "mean"}
    assert results["samples"]["locomotion"] == {"episodes": 2, "samples": 6, "selection": LOCOMOTION_SELECTION.description}
    assert set(results["ablations"]) == {"no_semantics", "no_guidance"}
    assert results["ablations"]["no_semantics"]["aggregation"]["sit"] == "best"
    assert len(results["benchmark"]["digests"]["locomotion"]) == 16
    json.dumps(results)  # plain JSON


def test_validation_catches_broken_results(results):
    bad = json.loads(json.dumps(results))
    del bad["sit"]["pene_max"]
    with pytest.raises(ValueRangeError, match="pene_max"):
        validate_results(bad)
    bad = json.loads(json.dumps(results))
    bad["aggregation"]["lie"] = "median"
    with pytest.raises(ValueRangeError):
        validate_results(bad)
    with pytest.raises(ValueRangeError):
        build_results({"dance": fake_block()["sit"]})
    partial = build_results({"sit": fake_block()["sit"]})  # tasks not run are left out
    assert "locomotion" not in partial and "sit" in partial


def test_markdown_has_the_paper_rows_marked(results):
    md = results_markdown(results)
    for system in ("SAMP", "GAMMA", "DIMOS", "OmniControl", "SSOMotion"):
        assert f"| {system} | paper" in md
    assert md.count(PAPER_NOTE) >= len(PAPER_ROWS)
    assert "| ours | this run (best, 2 episodes / 6 samples)" in md
    assert "| ours: no_semantics | ablation" in md and "| ours: no_guidance | ablation" in md
    assert "| ours | this run (mean" in md  # prediction is averaged over all samples
    assert "0.02 |" in md and "40.48" in md and "0.095" in md  # numbers of the paper's tables


def _non_blank(path) -> bool:
    img = np.asarray(Image.open(path).convert("RGB"), dtype=float)
    return img.std() > 5 and len(np.unique(img.reshape(-1, 3), axis=0)) > 10


@pytest.mark.slow
def test_write_report_files(results, tmp_path):
    loco = locomotion_episodes(room_seeds=(90_000,), config=LocomotionConfig(pairs_per_room=2))
    paths = {}
    for e in loco:  # a straight walk and a second, wobbly sample
        t = np.linspace(0, 1, 40)[:, None]
        line = np.asarray(e.start) + t * (np.asarray(e.goal) - np.asarray(e.start))
        paths[e.id] = [line, line + 0.1 * np.sin(6 * t)]
    out = write_report(tmp_path, results, loco.episodes, paths)
    assert out["json"].name == "results.json" and json.loads(out["json"].read_text()) == results
    md = out["md"].read_text()
    assert "## Plots" in md and "plots/bars_locomotion_min_dist.png" in md
    n_metrics = sum(len(v) for v in TASK_METRICS.values())
    assert len(out["bars"]) == n_metrics and len(out["maps"]) == 2
    for p in out["bars"] + out["maps"]:
        assert p.exists() and _non_blank(p)
    assert not list(tmp_path.rglob(".*.png*"))  # atomic writes leave no temporaries
    assert paper_value("locomotion", "min_dist") == 0.02 and paper_value("locomotion", "success") is None


def test_locomotion_map_skips_episodes_without_a_path(tmp_path):
    loco = locomotion_episodes(room_seeds=(90_001,), config=LocomotionConfig(pairs_per_room=2))
    e = loco.episodes[0]
    out = plot_locomotion_maps(loco, {e.id: np.array([e.start, e.goal])}, tmp_path)
    assert [p.name for p in out] == ["loco_locomotion_cluttered_90001_00.png"] and _non_blank(out[0])


def test_locomotion_map_of_samples_of_different_lengths(tmp_path):
    """Each sample stops when it is done, so the paths of an episode's samples differ in length."""
    loco = locomotion_episodes(room_seeds=(90_001,), config=LocomotionConfig(pairs_per_room=1))
    e = loco.episodes[0]
    line = np.linspace(e.start, e.goal, 40)
    out = plot_locomotion_maps(loco, {e.id: [line, line[:25] + 0.1]}, tmp_path)
    assert len(out) == 1 and _non_blank(out[0])
