"""``ssomotion evaluate all --ablations`` end to end on a tiny checkpoint (two episodes per
benchmark), as one run and as two shards joined by ``ssomotion evaluate merge``: the same
report, number for number, although one shard ran in two worker processes (``--workers``);
and the refusals: bad shard specs, shards that do not belong together, Ctrl-C."""

from __future__ import annotations

import hashlib
import json
import multiprocessing
import os
import shutil
import signal
from pathlib import Path

import pytest

from ssomotion.cli import main
from ssomotion.evaluation.reference import TASK_METRICS
from ssomotion.evaluation.systems import ABLATIONS, FULL_MODEL

SMOKE = ["--episodes", "2", "--samples", "1", "--steps", "1", "--extra-rounds", "0", "--quiet"]
SYSTEMS = [FULL_MODEL.name] + [s.name for s in ABLATIONS]
TASKS = ("locomotion", "sit", "lie", "prediction")


@pytest.fixture(scope="module")
def checkpoint(tiny_ckpt) -> Path:
    return tiny_ckpt


@pytest.fixture(scope="module")
def corpus(tmp_path_factory) -> Path:
    from ssomotion.data.corpus import BuildConfig, build_corpus

    out = tmp_path_factory.mktemp("corpus") / "corpus"
    build_corpus(BuildConfig(out=out, synthetic=6, paired=12, use_shipped=False, bvh=[], test_fraction=0.5, progress=False))
    return out


@pytest.fixture(scope="module")
def runs(tmp_path_factory, checkpoint, corpus) -> Path:
    """``evaluate all --ablations`` on two episodes per benchmark: ``whole`` (one run,
    here), ``shard0`` (0/2, here) and ``shard1`` (1/2, in two worker processes)."""
    root = tmp_path_factory.mktemp("runs")
    args = ["evaluate", "all", "--checkpoint", str(checkpoint), "--corpus", str(corpus), "--ablations", *SMOKE]
    assert main([*args, "-o", str(root / "whole")]) == 0
    assert main([*args, "--shard", "0/2", "-o", str(root / "shard0")]) == 0
    assert main([*args, "--shard", "1/2", "--workers", "2", "-o", str(root / "shard1")]) == 0
    return root


def _results(folder: Path) -> dict:
    res = json.loads((folder / "results.json").read_text())
    res["meta"].pop("seconds")  # wall time, the one thing that differs
    return res


def _md(folder: Path) -> list[str]:
    return [line for line in (folder / "results.md").read_text().splitlines() if not line.startswith("- seconds:")]


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("ssomotion evaluate: error:"), err
    return err[0]


# --------------------------------------------------------------------------- the smoke run
@pytest.mark.slow
def test_evaluate_all_with_ablations_end_to_end(runs):
    out = runs / "whole"
    res = json.loads((out / "results.json").read_text())
    assert set(res["benchmark"]["digests"]) == set(TASKS)
    assert res["aggregation"] == {"locomotion": "best", "sit": "best", "lie": "best", "prediction": "mean"}
    for task in TASKS:
        assert set(TASK_METRICS[task]) <= set(res[task])
        assert res["samples"][task]["episodes"] == 2 and res["samples"][task]["samples"] == 2
    twins = [f"{n} [mean]" for n in SYSTEMS[:-1]]  # the baseline has no [mean] twin
    assert sorted(res["ablations"]) == sorted(SYSTEMS[1:] + twins)
    for name in SYSTEMS[1:]:
        assert set(res["ablations"][name]) >= set(TASKS)
    for name in twins:  # prediction is always the mean: no twin there
        assert set(TASKS) - set(res["ablations"][name]) == {"prediction"}
    assert "skipped" not in res["meta"] and res["meta"]["checkpoint sha256"]
    samples = json.loads((out / "samples.json").read_text())
    assert {t: sorted(by) for t, by in samples.items()} == {t: sorted(SYSTEMS) for t in TASKS}
    plots = {p.name for p in (out / "plots").glob("*.png")}
    assert {f"bars_{t}_{TASK_METRICS[t][0]}.png" for t in TASKS} <= plots
    assert {"loco_locomotion_cluttered_90000_00.png", "loco_locomotion_cluttered_90000_01.png"} <= plots
    assert "## Interaction: lie" in (out / "results.md").read_text()


# --------------------------------------------------------------------------- shards
@pytest.mark.slow
def test_a_shard_holds_its_episodes_records_and_settings(runs, checkpoint):
    for i in (0, 1):
        doc = json.loads((runs / f"shard{i}" / "shard.json").read_text())
        assert doc["format"] == "ssomotion-eval-shard-1" and doc["shard"] == {"index": i, "count": 2}
        assert doc["benchmark"]["name"] == "all" and doc["benchmark"]["version"] == "ssomotion-bench-1"
        assert doc["checkpoint"]["sha256"] == hashlib.sha256(checkpoint.read_bytes()).hexdigest()
        assert doc["checkpoint"]["name"] == "tiny.pt"
        s = doc["settings"]
        assert (s["samples"], s["steps"], s["seed"], s["ablations"], s["episodes"]) == (1, 1, 0, True, 2)
        for e in doc["episodes"]:
            assert e["skipped"] is None and sorted(e["samples"]) == sorted(SYSTEMS)
            assert all(len(v) == 1 for v in e["samples"].values())
            assert set(TASK_METRICS[e["task"]]) <= set(e["samples"]["ours"][0])
            assert ("paths" in e) == (e["task"] == "locomotion")
        assert {t: len(d["episodes"]) for t, d in doc["episode_sets"].items()} == {t: 2 for t in TASKS}
    assert not list((runs / "shard0").glob("results.*"))
    # the shards split the run by scenes: every episode in exactly one shard, a scene's all in one
    held = [[(e["task"], e["index"]) for e in json.loads((runs / f"shard{i}" / "shard.json").read_text())["episodes"]]
            for i in (0, 1)]
    assert held[0] and held[1] and not set(held[0]) & set(held[1])
    sets = json.loads((runs / "shard0" / "shard.json").read_text())["episode_sets"]
    assert sorted(held[0] + held[1]) == sorted((t, i) for t in TASKS for i in range(len(sets[t]["episodes"])))
    scene_of = {(t, i): json.dumps(e.get("scene"), sort_keys=True) if e.get("scene") else f"{t}/{i}"
                for t in TASKS for i, e in enumerate(sets[t]["episodes"])}
    assert not {scene_of[k] for k in held[0]} & {scene_of[k] for k in held[1]}


@pytest.mark.slow
def test_merged_shards_give_the_report_of_one_run(runs, tmp_path, capsys):
    out = tmp_path / "merged"
    assert main(["evaluate", "merge", str(runs / "shard1"), str(runs / "shard0"), "-o", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    whole = runs / "whole"
    assert _results(out) == _results(whole)  # every number, bit for bit (and every other field)
    assert (out / "samples.json").read_text() == (whole / "samples.json").read_text()
    assert _md(out) == _md(whole)
    plots = sorted(p.name for p in (whole / "plots").iterdir())
    assert sorted(p.name for p in (out / "plots").iterdir()) == plots
    assert all((out / "plots" / n).read_bytes() == (whole / "plots" / n).read_bytes() for n in plots)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["merged"]  # no staging folder left
    # the options may come first, as in most commands
    first = tmp_path / "options_first"
    assert main(["evaluate", "merge", "-o", str(first), str(runs / "shard0"), str(runs / "shard1")]) == 0
    assert _results(first) == _results(whole)


def test_ctrl_c_with_workers_stops_cleanly(checkpoint, tmp_path, monkeypatch, capsys, terminal_sigint):
    """Ctrl-C once the workers are up: exit 130, every worker gone, no output at all."""
    from ssomotion.evaluation import parallel

    start = parallel.WorkerPool.start

    def start_then_ctrl_c(self):
        start(self)
        os.kill(os.getpid(), signal.SIGINT)  # KeyboardInterrupt at once, still inside start()

    monkeypatch.setattr(parallel.WorkerPool, "start", start_then_ctrl_c)
    out = tmp_path / "out"
    assert main(["evaluate", "locomotion", "--checkpoint", str(checkpoint), *SMOKE, "--workers", "2", "-o", str(out)]) == 130
    assert "interrupted" in capsys.readouterr().err
    assert multiprocessing.active_children() == []
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------- refusals
@pytest.mark.parametrize("spec", ["3/2", "2/2", "a/b", "1", "0/0", "-1/2", "1/2/3", ""])
def test_bad_shard_spec_is_one_line_exit_2(spec, checkpoint, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["evaluate", "locomotion", "--checkpoint", str(checkpoint), *SMOKE, f"--shard={spec}", "-o", str(out)]) == 2
    assert "--shard must be I/N" in _one_line_error(capsys)
    assert list(tmp_path.iterdir()) == []


def test_bad_worker_count_and_stray_folders(checkpoint, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["evaluate", "locomotion", "--checkpoint", str(checkpoint), *SMOKE, "--workers", "0", "-o", str(out)]) == 2
    assert "--workers must be >= 1" in _one_line_error(capsys)
    assert main(["evaluate", "locomotion", "somewhere", "--checkpoint", str(checkpoint), "-o", str(out)]) == 2
    assert "for `ssomotion evaluate merge" in _one_line_error(capsys)
    assert list(tmp_path.iterdir()) == []


def _edited(src: Path, dest: Path, edit) -> Path:
    shutil.copytree(src, dest)
    doc = json.loads((dest / "shard.json").read_text())
    edit(doc)
    (dest / "shard.json").write_text(json.dumps(doc))
    return dest


def _set(*path_value):
    *path, value = path_value

    def edit(doc):
        d = doc
        for k in path[:-1]:
            d = d[k]
        d[path[-1]] = value
    return edit


@pytest.mark.slow
@pytest.mark.parametrize("case, expected", [
    ("missing", "shard(s) 1/2 missing"),
    ("duplicate", "shard 0/2 given twice"),
    ("checkpoint", "different checkpoint (sha256)"),
    ("samples", "different samples"),
    ("steps", "different steps"),
    ("seed", "different seed"),
    ("ablations", "different ablations"),
    ("version", "different benchmark version"),
    ("count", "different shard count"),
    ("not a shard", "not a shard folder"),
    ("no shards", "merge needs the shard folders"),
    ("run option", "merge takes the settings from its shards, not --samples"),
])
def test_merge_refuses_shards_that_do_not_belong_together(case, expected, runs, tmp_path, capsys):
    s0, s1 = runs / "shard0", runs / "shard1"
    edits = {"checkpoint": _set("checkpoint", "sha256", "0" * 64), "samples": _set("settings", "samples", 2),
             "steps": _set("settings", "steps", 3), "seed": _set("settings", "seed", 1),
             "ablations": _set("settings", "ablations", False), "version": _set("benchmark", "version", "ssomotion-bench-0"),
             "count": _set("shard", "count", 3)}
    if case in edits:
        shards = [s0, _edited(s1, tmp_path / "edited", edits[case])]
    else:
        (tmp_path / "empty").mkdir()
        shards = {"missing": [s0], "duplicate": [s0, s0], "not a shard": [s0, tmp_path / "empty"], "no shards": [],
                  "run option": [s0, s1, "--samples", "3"]}[case]
    out = tmp_path / "out"
    assert main(["evaluate", "merge", *map(str, shards), "-o", str(out)]) == 2
    assert expected in _one_line_error(capsys)
    assert not out.exists()


def test_merge_help(capsys):
    with pytest.raises(SystemExit) as e:
        main(["evaluate", "merge", "--help"])
    assert e.value.code == 0
    text = capsys.readouterr().out
    assert text.startswith("usage: ssomotion evaluate merge SHARD_DIR") and "--checkpoint" not in text
    with pytest.raises(SystemExit):
        main(["evaluate", "--help"])
    text = capsys.readouterr().out
    assert "--workers" in text and "--shard" in text and "merge" in text
