"""The episode sets a run evaluates: the benchmark names of the command line and their
tasks (:data:`BENCHMARKS`, :func:`tasks_of`); the procedural benchmark's sets
(:func:`generate_set`; the first N of a set, :func:`first_episodes`) or the lists saved in
a folder (:func:`benchmark_sets`); the episodes of a scene file the user passes
(:func:`scene_sets`); and the prediction benchmark's corpus (:func:`with_corpus`, the
built-in one when none is named; :func:`open_test_corpus`, its held-out windows).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Mapping, Sequence

from ssomotion.errors import SSOMotionError
from ssomotion.evaluation.episodes import (
    DEFAULT_LOCOMOTION,
    LOCOMOTION_ROOM_SEEDS,
    TASKS,
    EpisodeSet,
    interaction_episodes,
    load_benchmark,
    locomotion_episodes,
    prediction_episodes_from_indices,
)
from ssomotion.evaluation.scenes import SceneSpec
from ssomotion.evaluation.systems import EvalConfig


#: Benchmark names of the command line and the tasks each runs.
BENCHMARKS: Mapping[str, tuple[str, ...]] = {
    "locomotion": ("locomotion",), "interaction": ("sit", "lie"), "prediction": ("prediction",), "all": TASKS,
}


def tasks_of(benchmark: str) -> tuple[str, ...]:
    """The tasks of a benchmark name (``locomotion``, ``interaction``, ``prediction``, ``all``)."""
    if benchmark not in BENCHMARKS:
        raise SSOMotionError(f"unknown benchmark {benchmark!r}; choose one of {', '.join(BENCHMARKS)}")
    return BENCHMARKS[benchmark]


def with_corpus(config: EvalConfig, cache: Path | None = None, progress: bool = True) -> EvalConfig:
    """``config`` with the prediction benchmark's corpus named: when it predicts on the
    generated benchmark without a corpus, the built-in one
    (:func:`~ssomotion.evaluation.builtin_corpus.ensure_builtin_corpus`, built into ``cache``
    the first time, with progress bars when ``progress``)."""
    if "prediction" not in config.tasks or config.corpus is not None or config.benchmark_dir is not None:
        return config
    from ssomotion.evaluation.builtin_corpus import ensure_builtin_corpus

    return dataclasses.replace(config, corpus=ensure_builtin_corpus(cache, progress=progress))


def open_test_corpus(path: str | Path):
    """The held-out windows of a corpus (``MotionCorpus(path, split="test")``, scene-paired);
    a missing or bad folder is one :class:`~ssomotion.errors.InputFileError`."""
    from ssomotion.data.dataset import MotionCorpus

    return MotionCorpus(path, split="test")


def first_episodes(episode_set: EpisodeSet, n: int | None) -> EpisodeSet:
    """The first ``n`` episodes of a set (all when ``n`` is None or not smaller)."""
    if n is None or n >= len(episode_set.episodes):
        return episode_set
    return EpisodeSet(episode_set.task, episode_set.episodes[:n], {**episode_set.params, "first": n}, episode_set.version)


def generate_set(task: str, limit: int | None = None, corpus=None) -> EpisodeSet:
    """The procedural benchmark's episodes of ``task`` (seed 0), the first ``limit`` if given.

    Locomotion episodes are drawn room by room (each room from its own generator), so the
    first ``limit`` come from the first ``ceil(limit / pairs_per_room)`` rooms alone.
    Prediction: one episode per scene-paired window of ``corpus`` (its test split).
    """
    if task == "locomotion":
        rooms = LOCOMOTION_ROOM_SEEDS
        if limit is not None:
            rooms = rooms[: math.ceil(limit / DEFAULT_LOCOMOTION.pairs_per_room)]
        return first_episodes(locomotion_episodes(rooms), limit)
    if task in ("sit", "lie"):
        return first_episodes(interaction_episodes(task), limit)
    if corpus is None:
        raise SSOMotionError("the prediction benchmark needs --corpus DIR")
    n = len(corpus) if limit is None else min(limit, len(corpus))
    return prediction_episodes_from_indices(corpus.root, range(n), "test")


def benchmark_sets(config: EvalConfig, corpus=None) -> dict[str, EpisodeSet]:
    """``{task: EpisodeSet}`` of the configured tasks (first ``config.episodes`` of each)."""
    if config.benchmark_dir is None:
        return {t: generate_set(t, config.episodes, corpus) for t in config.tasks}
    saved = load_benchmark(config.benchmark_dir)
    missing = [t for t in config.tasks if t not in saved]
    if missing:
        files = ", ".join(f"{t}.json" for t in missing)
        raise SSOMotionError(f"{config.benchmark_dir}: no episode list for {', '.join(missing)} (expected {files})")
    return {t: first_episodes(saved[t], config.episodes) for t in config.tasks}


def scene_sets(path: str | Path, tasks: Sequence[str], fmt: str = "auto", pairs: int = 10, seed: int = 0,
               limit: int | None = None) -> dict[str, EpisodeSet]:
    """Episodes of a scene file the user passes (PROX, PROX-E, Replica, any mesh; ``fmt`` as
    :func:`~ssomotion.scene.loaders.load_scene`): ``pairs`` walks between points of its
    loose walkable map (its SSO's) on opposite sides of its objects, and a sit / lie on each
    seat / bed (annotated surfaces, else found in its SSO); the ``tasks`` among locomotion,
    sit and lie, the first ``limit`` of each. A task the scene offers nothing for is an
    error naming the file."""
    from ssomotion.evaluation.episodes import scene_episodes
    from ssomotion.occupancy import voxelize
    from ssomotion.synthesis.navigation import WalkableMap

    spec = SceneSpec("file", path=str(Path(path).resolve()), format=fmt)
    scene = spec.build()
    occ = voxelize(scene)
    sets = scene_episodes(scene, spec, WalkableMap.from_occupancy(occ, "loose"), occupancy=occ, pairs=pairs, seed=seed)
    missing = [t for t in tasks if t not in sets or not sets[t].episodes]
    if missing:
        raise SSOMotionError(f"{path}: no {' / '.join(missing)} episodes: the scene has no "
                             f"{'walkable floor' if 'locomotion' in missing else 'seat or bed'} for them "
                             f"(annotated or found in its SSO)")
    return {t: first_episodes(sets[t], limit) for t in tasks}
