"""Sharded evaluation: ``ssomotion evaluate BENCHMARK --shard I/N`` and ``ssomotion evaluate merge``.

A shard ``I/N`` runs whole scenes: the k-th scene of the run (scenes in the order of their
first episode, :func:`~ssomotion.evaluation.parallel.scenes_in_order`; an episode without a
scene is one of its own) belongs to shard ``k % N`` with all its episodes, because a scene's
episodes are rolled out in one batch (:meth:`~ssomotion.evaluation.runner.Evaluation.run_group`)
and a batch of other rows would round differently. The seeds are an unsharded run's
(:func:`~ssomotion.evaluation.systems.sample_seed` depends on the episode's index in its
set, not on the shard). It writes ``shard.json`` (format
:data:`SHARD_FORMAT`) into its output folder::

    {
      "format": "ssomotion-eval-shard-1",
      "shard": {"index": I, "count": N},
      "benchmark": {"name": "all", "tasks": [...], "version": "ssomotion-bench-1", "digests": {task: digest}},
      "checkpoint": {"checkpoint": path, "name": file name, "sha256": ..., "model": ..., "body": ...},
      "settings": {"samples", "report", "episodes", "ablations", "seed", "steps", "extra_rounds",
                   "rollout": {every RolloutConfig field}, "metrics": {every MetricConfig field},
                   "corpus", "benchmark_dir"},
      "episode_sets": {task: the whole set, as EpisodeSet.to_json()},
      "episodes": [{"task", "index", "id", "seconds", "skipped": null or why,
                    "samples": {system: [metrics of sample 0, 1, ...]},
                    "paths": {"ours": [[[x, y], ...] per sample]}  # locomotion only: the maps
                   }, ...]
    }

Every sample's metrics are kept, so ``merge`` recomputes every aggregate (the mean over
samples and the best of k) exactly as one unsharded run does: :func:`merge_shards` checks
that the shards belong together (the same benchmark and version, episode lists, checkpoint
hash, body, samples, steps, seed, ablations and the other settings; shard ids ``0 .. N-1``
each exactly once), then :func:`~ssomotion.evaluation.records.assemble` builds the same
``results.json`` from their records, and :func:`~ssomotion.evaluation.records.write_outputs`
the same ``results.md``, ``samples.json`` and plots. JSON floats round-trip exactly.
"""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from ssomotion.errors import InputFileError, SSOMotionError, ValueRangeError
from ssomotion.evaluation.episodes import EpisodeSet
from ssomotion.evaluation.metrics import MetricConfig
from ssomotion.evaluation.jobs import episode_items
from ssomotion.evaluation.records import EpisodeRecord, EvalRun, assemble, check_out
from ssomotion.evaluation.scoring import Scored
from ssomotion.evaluation.systems import FULL_MODEL, EvalConfig, ModelInfo
from ssomotion.io import save_json
from ssomotion.synthesis.rollout import RolloutConfig

SHARD_FORMAT = "ssomotion-eval-shard-1"
SHARD_FILE = "shard.json"
_SPEC = re.compile(r"^\s*(\d+)\s*/\s*(\d+)\s*$")


@dataclasses.dataclass(frozen=True)
class Shard:
    """Shard ``index`` of ``count``: the episodes of every ``count``-th scene from the
    ``index``-th (see the module docstring)."""

    index: int
    count: int

    def __post_init__(self) -> None:
        if not 0 <= self.index < self.count:
            raise ValueRangeError(f"--shard must be I/N with 0 <= I < N, got {self.index}/{self.count}")

    def items(self, items: Sequence[tuple[str, int, Any]]) -> list[tuple[str, int, Any]]:
        """This shard's share of a run's ``(task, index, episode)`` items, in their order."""
        from ssomotion.evaluation.parallel import scenes_in_order

        mine = {pos for k, group in enumerate(scenes_in_order(items)) if k % self.count == self.index for pos in group}
        return [item for pos, item in enumerate(items) if pos in mine]

    def __str__(self) -> str:
        return f"{self.index}/{self.count}"


def parse_shard(spec: str) -> Shard:
    """``"I/N"`` -> :class:`Shard` (``0 <= I < N``); anything else is a :class:`ValueRangeError`."""
    m = _SPEC.match(str(spec))
    if m is None:
        raise ValueRangeError(f"--shard must be I/N (two whole numbers, 0 <= I < N, e.g. 0/4), got {spec!r}")
    return Shard(int(m.group(1)), int(m.group(2)))


# =========================================================================== writing
def settings_of(config: EvalConfig) -> dict[str, Any]:
    """The settings a shard records (and merge compares)."""
    return {
        "samples": config.samples, "report": config.report, "episodes": config.episodes, "ablations": config.ablations,
        "seed": config.seed, "steps": config.rollout.steps, "extra_rounds": config.rollout.extra_rounds,
        "rollout": dataclasses.asdict(config.rollout), "metrics": dataclasses.asdict(config.metrics),
        "corpus": None if config.corpus is None else str(config.corpus),
        "benchmark_dir": None if config.benchmark_dir is None else str(config.benchmark_dir),
    }


def record_to_json(r: EpisodeRecord) -> dict[str, Any]:
    """One episode record as shard JSON (pelvis paths only where a plot uses them:
    the full model on locomotion)."""
    out: dict[str, Any] = {"task": r.task, "index": r.index, "id": r.id, "seconds": r.seconds, "skipped": r.skipped,
                           "samples": {name: [dict(s.metrics) for s in scored] for name, scored in r.samples.items()}}
    if r.task == "locomotion" and FULL_MODEL.name in r.samples:
        out["paths"] = {FULL_MODEL.name: [np.asarray(s.pelvis_xy, np.float64).tolist() for s in r.samples[FULL_MODEL.name]]}
    return out


def record_from_json(d: Mapping[str, Any]) -> EpisodeRecord:
    paths = d.get("paths", {})
    samples = {}
    for name, metrics in d["samples"].items():
        xy = paths.get(name)
        samples[name] = [Scored(dict(m), None if xy is None else np.asarray(xy[k], np.float64)) for k, m in enumerate(metrics)]
    return EpisodeRecord(str(d["task"]), int(d["index"]), str(d["id"]), samples, d.get("skipped"), float(d.get("seconds", 0.0)))


def shard_json(benchmark: str, config: EvalConfig, info: ModelInfo, sets: Mapping[str, EpisodeSet], shard: Shard,
               records: Sequence[EpisodeRecord]) -> dict[str, Any]:
    """The ``shard.json`` object of a shard's records."""
    versions = sorted({s.version for s in sets.values()})
    return {
        "format": SHARD_FORMAT,
        "shard": {"index": shard.index, "count": shard.count},
        "benchmark": {"name": benchmark, "tasks": list(sets), "version": versions[0] if len(versions) == 1 else versions,
                      "digests": {t: s.digest for t, s in sets.items()}},
        "checkpoint": info.to_json(),
        "settings": settings_of(config),
        "episode_sets": {t: s.to_json() for t, s in sets.items()},
        "episodes": [record_to_json(r) for r in records],
    }


def write_shard(out: str | Path, doc: Mapping[str, Any]) -> Path:
    """Write ``out/shard.json`` (atomic: a failed or interrupted run leaves no shard file)."""
    out = check_out(out)
    return save_json(out / SHARD_FILE, doc, indent=None)  # compact: the pelvis paths are long


# =========================================================================== merging
def load_shard(path: str | Path) -> dict[str, Any]:
    """A shard folder's (or ``shard.json``'s) contents, checked for its format."""
    path = Path(path)
    file = path / SHARD_FILE if path.is_dir() else path
    if not file.is_file():
        raise InputFileError(path, f"not a shard folder (no {SHARD_FILE}; write one with `ssomotion evaluate BENCHMARK "
                                   "--shard I/N -o DIR`)")
    try:
        doc = json.loads(file.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputFileError(file, f"cannot read the shard ({exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != SHARD_FORMAT:
        got = doc.get("format") if isinstance(doc, dict) else type(doc).__name__
        raise InputFileError(file, f"not a shard file (format {got!r}, expected {SHARD_FORMAT!r})")
    missing = [k for k in ("shard", "benchmark", "checkpoint", "settings", "episode_sets", "episodes") if k not in doc]
    if missing:
        raise InputFileError(file, f"shard file lacks {', '.join(missing)}")
    return doc


#: What must agree between shards: (label, getter).
_MUST_MATCH: tuple[tuple[str, Any], ...] = (
    ("benchmark", lambda d: d["benchmark"]["name"]),
    ("benchmark version", lambda d: d["benchmark"]["version"]),
    ("episode lists (digests)", lambda d: d["benchmark"]["digests"]),
    ("checkpoint (sha256)", lambda d: d["checkpoint"]["sha256"]),
    ("body model", lambda d: d["checkpoint"]["body"]),
    ("samples", lambda d: d["settings"]["samples"]),
    ("steps", lambda d: d["settings"]["steps"]),
    ("seed", lambda d: d["settings"]["seed"]),
    ("ablations", lambda d: d["settings"]["ablations"]),
    ("report", lambda d: d["settings"]["report"]),
    ("episodes", lambda d: d["settings"]["episodes"]),
    ("rollout settings", lambda d: d["settings"]["rollout"]),
    ("metric settings", lambda d: d["settings"]["metrics"]),
    ("shard count", lambda d: d["shard"]["count"]),
)


def _short(v: Any) -> str:
    s = json.dumps(v, sort_keys=True) if not isinstance(v, str) else v
    return s if len(s) <= 60 else s[:57] + "..."


def check_shards(docs: Sequence[tuple[str, Mapping[str, Any]]]) -> None:
    """Raise a one-line :class:`SSOMotionError` unless ``docs`` (``(name, shard.json)``) are
    all the shards of one run: the same settings, ids ``0 .. N-1`` each exactly once."""
    if not docs:
        raise SSOMotionError("merge needs the shard folders: ssomotion evaluate merge SHARD_DIR... -o OUT")
    first_name, first = docs[0]
    for name, doc in docs[1:]:
        for label, get in _MUST_MATCH:
            try:
                a, b = get(first), get(doc)
            except (KeyError, TypeError):
                raise SSOMotionError(f"cannot merge: {name} is not a complete shard file (no {label})") from None
            if a != b:
                raise SSOMotionError(f"cannot merge shards with different {label}: {first_name} has {_short(a)}, "
                                     f"{name} has {_short(b)}")
    count = int(first["shard"]["count"])
    seen: dict[int, str] = {}
    for name, doc in docs:
        i = int(doc["shard"]["index"])
        if not 0 <= i < count:
            raise SSOMotionError(f"cannot merge: {name} has shard id {i}/{count}")
        if i in seen:
            raise SSOMotionError(f"cannot merge: shard {i}/{count} given twice ({seen[i]} and {name})")
        seen[i] = name
    missing = [f"{i}/{count}" for i in range(count) if i not in seen]
    if missing:
        raise SSOMotionError(f"cannot merge: shard(s) {', '.join(missing)} missing (got {len(seen)} of {count})")


def config_of(doc: Mapping[str, Any]) -> EvalConfig:
    """The :class:`EvalConfig` a shard ran with (as far as the report uses it)."""
    s = doc["settings"]
    return EvalConfig(tasks=tuple(doc["benchmark"]["tasks"]), samples=int(s["samples"]), report=s["report"],
                      episodes=s["episodes"], ablations=bool(s["ablations"]), seed=int(s["seed"]),
                      corpus=None if s["corpus"] is None else Path(s["corpus"]),
                      benchmark_dir=None if s["benchmark_dir"] is None else Path(s["benchmark_dir"]),
                      rollout=RolloutConfig(**s["rollout"]), metrics=MetricConfig(**s["metrics"]), progress=False)


def merge_shards(paths: Sequence[str | Path]) -> EvalRun:
    """The :class:`EvalRun` of all the shards of one run (see the module docstring); the
    same ``results`` as the unsharded run gives."""
    docs = [(str(p), load_shard(p)) for p in paths]
    check_shards(docs)
    docs.sort(key=lambda nd: int(nd[1]["shard"]["index"]))
    first = docs[0][1]
    try:
        sets = {t: EpisodeSet.from_json(d, what=f"{docs[0][0]}: {t} episode set") for t, d in first["episode_sets"].items()}
        config = config_of(first)
        info = ModelInfo.from_json(first["checkpoint"])
        records: list[EpisodeRecord] = []
        everything = episode_items(sets)
        for name, doc in docs:
            shard = Shard(int(doc["shard"]["index"]), int(doc["shard"]["count"]))
            mine = {(task, index) for task, index, _ in shard.items(everything)}
            for r in map(record_from_json, doc["episodes"]):
                if (r.task, r.index) not in mine:
                    raise SSOMotionError(f"cannot merge: {name} (shard {shard}) holds {r.task} episode {r.index}, "
                                         "which is not in that shard")
                records.append(r)
    except (KeyError, TypeError, ValueError) as exc:
        raise SSOMotionError(f"cannot merge: a shard file is incomplete or edited ({type(exc).__name__}: {exc})") from None
    try:
        return assemble(config, info, sets, records)
    except ValueRangeError as exc:
        raise SSOMotionError(f"cannot merge: {exc}") from None
