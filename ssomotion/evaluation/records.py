"""What a run keeps and writes: each episode's :class:`EpisodeRecord` (every system's
:class:`~ssomotion.evaluation.scoring.Scored` samples: the unit of work of a run, a worker
process and a shard), the per-system :class:`SampleLog` s, and :func:`assemble`, which turns
the records (from this process, worker processes or merged shards, in any order) into the
:class:`EvalRun` and its ``results.json`` object, bit for bit the same from the same
records. Aggregation per episode over samples (:func:`aggregate_logs`): ``mean`` (every
sample, as DIMOS), ``best`` (the sample chosen by the official SSOMotion rule of the task,
as the SSOMotion scripts) or ``both`` (``best`` in the main table, ``mean`` as extra rows
named ``"<system> [mean]"``, the baseline excepted); prediction is always ``mean`` (the
official script averages every sample). :func:`write_outputs` writes ``results.json``,
``results.md``, ``samples.json`` (every sample's metrics) and the plots, atomically.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from ssomotion.errors import SSOMotionError, ValueRangeError
from ssomotion.evaluation.episodes import EpisodeSet
from ssomotion.evaluation.jobs import SceneCache
from ssomotion.evaluation.metrics import SELECTIONS, aggregate
from ssomotion.evaluation.scoring import METRIC_MAP, Scored
from ssomotion.evaluation.systems import FULL_MODEL, EvalConfig, ModelInfo, System
from ssomotion.io import save_json
from ssomotion.scene.scene import Scene
from ssomotion.synthesis.config import DEFAULT_NAVIGATION


@dataclass
class SampleLog:
    """Every sample of one system on one task: metrics, episode ids, pelvis paths."""

    metrics: list[dict[str, float]] = field(default_factory=list)
    episode_ids: list[str] = field(default_factory=list)
    paths: dict[str, list[np.ndarray]] = field(default_factory=dict)

    def add(self, episode_id: str, scored: Scored) -> None:
        self.metrics.append(scored.metrics)
        self.episode_ids.append(episode_id)
        if scored.pelvis_xy is not None:
            self.paths.setdefault(episode_id, []).append(scored.pelvis_xy)


@dataclass
class EpisodeRecord:
    """What every system did on one episode: the unit of work of a run, of a worker process
    and of a shard (:mod:`ssomotion.evaluation.shards`).

    Attributes:
        task: the episode's task.
        index: its index in the task's episode set (seeds its samples, :func:`~ssomotion.evaluation.systems.sample_seed`).
        id: the episode id.
        samples: ``{system name: [Scored, ...]}`` in sample order (empty when skipped).
        skipped: why the episode could not be run (planning failed), or None.
        seconds: time spent on it.
    """

    task: str
    index: int
    id: str
    samples: dict[str, list[Scored]] = field(default_factory=dict)
    skipped: str | None = None
    seconds: float = 0.0


@dataclass
class EvalRun:
    """What :func:`~ssomotion.evaluation.runner.evaluate` produced: ``results`` (the ``results.json`` object), the sample
    logs ``{task: {system: SampleLog}}``, the episode sets, the prepared scenes (None when
    the episodes ran elsewhere: worker processes, shards) and the episode records."""

    results: dict[str, Any]
    logs: dict[str, dict[str, SampleLog]]
    episode_sets: dict[str, EpisodeSet]
    scenes: SceneCache | None = None
    records: list[EpisodeRecord] = field(default_factory=list)


def assemble(config: EvalConfig, info: ModelInfo, sets: Mapping[str, EpisodeSet], records: Sequence[EpisodeRecord]) -> EvalRun:
    """The :class:`EvalRun` of a run's episode records (from this process, worker processes
    or merged shards: the same records give the same ``results.json`` bit for bit). The
    records are taken in set order whatever order they come in; each episode of ``sets``
    needs exactly one."""
    from ssomotion.evaluation.report import build_results  # imports matplotlib: only when needed

    by_key = {}
    for r in records:
        if (r.task, r.index) in by_key:
            raise ValueRangeError(f"two records of {r.task} episode {r.index} ({r.id})")
        by_key[(r.task, r.index)] = r
    ordered: list[EpisodeRecord] = []
    for task, s in sets.items():
        for i, e in enumerate(s.episodes):
            r = by_key.pop((task, i), None)
            if r is None:
                raise ValueRangeError(f"no record of {task} episode {i} ({e.id})")
            if r.id != e.id:
                raise ValueRangeError(f"{task} episode {i} is {e.id}, but its record is of {r.id}")
            ordered.append(r)
    if by_key:
        raise ValueRangeError(f"records of episodes that are not in the sets: {sorted(by_key)[:3]}")
    logs = {task: {s.name: SampleLog() for s in config.systems} for task in sets}
    skipped, seconds = [], {task: 0.0 for task in sets}
    for r in ordered:
        seconds[r.task] += r.seconds
        if r.skipped is not None:
            skipped.append(f"{r.id}: {r.skipped}")
            continue
        for name, scored in r.samples.items():
            for s in scored:
                logs[r.task][name].add(r.id, s)
    for task, by_system in logs.items():
        if not by_system[FULL_MODEL.name].metrics:
            reasons = [s for s in skipped if any(s.startswith(f"{e.id}:") for e in sets[task].episodes)]
            raise SSOMotionError(f"no {task} episode could be run ({'; '.join(reasons[-3:])})")
    main, ablations = aggregate_logs(logs, config.systems, config.report)
    results = build_results(main, ablations, sets, run_meta(config, info, sets, seconds, skipped))
    return EvalRun(results, logs, dict(sets), None, ordered)


def run_meta(config: EvalConfig, info: ModelInfo, sets: Mapping[str, EpisodeSet], seconds: Mapping[str, float],
             skipped: Sequence[str] = ()) -> dict[str, Any]:
    """The run's ``meta`` block (printed under "Run" in ``results.md``)."""
    cfg = config
    meta: dict[str, Any] = {
        "checkpoint": info.checkpoint, "checkpoint sha256": info.sha256, "model": info.model,
        "samples per episode": cfg.samples, "denoising steps": cfg.rollout.steps,
        "extra rounds": cfg.rollout.extra_rounds, "seed": cfg.seed, "report": cfg.report,
        "aggregation": aggregation_note(cfg.report),
        "episodes": ", ".join(f"{t} {len(s.episodes)}" for t, s in sets.items())
                    + ("" if cfg.episodes is None else f" (the first {cfg.episodes} of each)"),
        "seeds": "sample k of episode i: SeedSequence([seed, i, k]), the same for every system",
    }
    for s in cfg.systems:
        meta[f"system {s.name}"] = s.description
    if "locomotion" in sets:
        radius = DEFAULT_NAVIGATION.radii[METRIC_MAP]
        meta["locomotion walkable map"] = f"navigation map {METRIC_MAP!r} of the scene's SSO (agent radius {radius} m)"
    if "prediction" in sets:
        meta["prediction frames"] = ("one 30-frame round from the window's first frame(s), its maps and its goal "
                                     "direction; compared with the window's frames (the first ones given)")
    meta["seconds"] = ", ".join(f"{t} {round(s, 1)}" for t, s in seconds.items()) + " (summed over episodes)"
    if skipped:
        meta["skipped"] = "; ".join(skipped)
    return meta


# =========================================================================== aggregation
def aggregation_note(report: str) -> str:
    """What the tables' numbers are, in words."""
    best = "best of the samples per episode by the official SSOMotion rule"
    mean = "mean over all samples (DIMOS)"
    return {"mean": mean, "best": best, "both": f"{best}; rows marked [mean]: {mean}"}[report] + "; prediction: always the mean"


def modes_for(task: str, report: str) -> tuple[str, ...]:
    """Aggregation modes of a task: the main one first (prediction: only ``mean``)."""
    if task not in SELECTIONS:
        return ("mean",)
    return ("best", "mean") if report == "both" else (report,)


def aggregate_log(task: str, log: SampleLog, mode: str) -> dict[str, Any]:
    """:func:`~ssomotion.evaluation.metrics.aggregate` of one system's samples on a task."""
    return aggregate(log.metrics, log.episode_ids, mode, SELECTIONS.get(task) if mode == "best" else None)


def aggregate_logs(logs: Mapping[str, Mapping[str, SampleLog]], systems: Sequence[System], report: str
                   ) -> tuple[dict[str, dict], dict[str, dict[str, dict]]]:
    """``(main, ablations)`` blocks for :func:`~ssomotion.evaluation.report.build_results`:
    the full model's main aggregation in ``main``; every other (system, mode) pair in
    ``ablations`` under the system's name, or ``"<name> [mean]"`` for the second mode of
    ``both`` (not for the baseline: its one sample per episode makes both the same)."""
    main: dict[str, dict] = {}
    ablations: dict[str, dict[str, dict]] = {}
    for task, by_system in logs.items():
        for system in systems:
            log = by_system[system.name]
            if not log.metrics:
                continue
            modes = modes_for(task, report)
            for k, mode in enumerate(modes[:1] if system.is_baseline else modes):
                agg = aggregate_log(task, log, mode)
                if system.name == FULL_MODEL.name and k == 0:
                    main[task] = agg
                else:
                    ablations.setdefault(system.name if k == 0 else f"{system.name} [{mode}]", {})[task] = agg
    return main, ablations


# =========================================================================== writing
def samples_json(run: EvalRun) -> dict[str, Any]:
    """Every sample's metrics: ``{task: {system: [{"episode": id, **metrics}, ...]}}``."""
    return {task: {name: [{"episode": e, **m} for e, m in zip(log.episode_ids, log.metrics)] for name, log in by.items()}
            for task, by in run.logs.items()}


def publish(staging: Path, out: Path) -> None:
    """Move everything in ``staging`` into ``out`` (the whole folder at once when ``out``
    does not exist yet; else entry by entry, replacing what is there)."""
    if not out.exists():
        os.replace(staging, out)
        return
    for entry in staging.iterdir():
        dest = out / entry.name
        if dest.is_dir() and not dest.is_symlink():
            shutil.rmtree(dest)
        os.replace(entry, dest)


def check_out(out: str | Path) -> Path:
    """``out`` as a Path; an existing non-folder is an error (checked before a run starts)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise SSOMotionError(f"{out}: exists and is not a folder; give --out a folder")
    return out


def metric_map(scenes: SceneCache | None, scene: Scene):
    """The walkable map the locomotion metric used in ``scene`` (navigation map
    :data:`~ssomotion.evaluation.scoring.METRIC_MAP`): the prepared one when ``scenes`` has it, else made afresh from the
    scene's SSO (the same map: it depends on the occupancy alone)."""
    if scenes is not None:
        try:
            return scenes.context_of(scene).planner.navigator.map(METRIC_MAP)
        except KeyError:
            pass
    from ssomotion.occupancy import voxelize
    from ssomotion.synthesis.navigation import Navigator

    return Navigator(voxelize(scene)).map(METRIC_MAP)


def write_outputs(run: EvalRun, out: str | Path) -> dict[str, Any]:
    """Write ``results.json``, ``results.md``, ``samples.json`` and the plots (bars per
    metric, a top-down map per locomotion episode with the full model's paths) into
    ``out``: everything is written to a hidden folder beside it first and moved in at the
    end, so a failed run leaves nothing behind. Returns the paths (as in ``out``)."""
    from ssomotion.evaluation.report import write_report

    out = check_out(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        loco = run.episode_sets.get("locomotion")
        paths = run.logs.get("locomotion", {}).get(FULL_MODEL.name, SampleLog()).paths
        files = write_report(staging, run.results, loco.episodes if loco else (), paths,
                             scenes=run.scenes.scenes if run.scenes is not None else None, walkable_for=partial(metric_map, run.scenes))
        save_json(staging / "samples.json", samples_json(run))
        publish(staging, out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    moved = lambda p: out / Path(p).relative_to(staging)  # noqa: E731
    return {"json": moved(files["json"]), "md": moved(files["md"]), "samples": out / "samples.json",
            "plots": [moved(p) for p in files["bars"] + files["maps"]]}
