"""Benchmark runs, the entry point: :class:`Evaluation` (runs the configured systems over
episodes), :func:`run_records` (the records of some episodes, here or in worker processes
set up by :func:`init_worker`) and :func:`evaluate` (one whole run, to an
:class:`~ssomotion.evaluation.records.EvalRun`). The pieces live beside it: the systems and
settings in :mod:`~ssomotion.evaluation.systems`, the episode sets in
:mod:`~ssomotion.evaluation.benchmarks`, the jobs in :mod:`~ssomotion.evaluation.jobs`,
scoring in :mod:`~ssomotion.evaluation.scoring`, and the records, aggregation and outputs
in :mod:`~ssomotion.evaluation.records`.

One run (:func:`evaluate`) goes through the benchmarks of an
:class:`~ssomotion.evaluation.systems.EvalConfig`:

* **locomotion** (:class:`~ssomotion.evaluation.episodes.LocomotionEpisode`): walk from the
  episode's start pose (standing, facing its heading) to its goal point; scored by
  :func:`~ssomotion.evaluation.metrics.locomotion_metrics` on the scene's tight walkable
  map (navigation agent radius 0.06 m);
* **sit / lie** (:class:`~ssomotion.evaluation.episodes.InteractionEpisode`): sit / lie on
  the episode's object instance from its start pose (the planner adds the walk to the
  approach pose); scored by :func:`~ssomotion.evaluation.metrics.interaction_metrics`
  against the object's own SDF;
* **prediction** (:class:`~ssomotion.evaluation.episodes.PredictionEpisode`): one round
  (S = 30 frames) from the first ``history`` frame(s) of a held-out corpus window, with the
  window's scene maps and goal direction (the ``dir_hint`` the model was trained with), and
  nothing else of the future; the round's 30 frames are compared with the window's
  (:func:`~ssomotion.evaluation.metrics.prediction_metrics`; the first ``history`` frames
  are the given ones).

Each scene is built once per :class:`~ssomotion.evaluation.scenes.SceneSpec` and prepared
once (:func:`~ssomotion.evaluation.jobs.prepare_scene_object`); each episode is planned
once, and every system rolls the same plan out with the same seeds: sample ``k`` of episode
``i`` uses :func:`~ssomotion.evaluation.systems.sample_seed` ``(seed, i, k)``. A system's K
samples of an episode run as one batched rollout (``num_samples = K``, ``sample_seeds`` =
those seeds; the prediction round likewise samples its K rows at once, one noise generator
per row), in which each sample still goes through the plan on its own: it stops when it
itself is done, its time is its own and its noise comes from its own seed alone, so sample
k is the 1-sample rollout with seed ``sample_seed(seed, i, k)`` up to the float rounding of
batched arithmetic.

The unit of work is one episode (:meth:`Evaluation.run_episode` ->
:class:`~ssomotion.evaluation.records.EpisodeRecord`: every system's samples, scored). A
record depends only on the settings and the episode's index in its set (the seeds above),
never on the process that made it or on what ran before, so the episodes can run here, in
worker processes (``workers``, :mod:`ssomotion.evaluation.parallel`) or in shards on
several machines (:mod:`ssomotion.evaluation.shards`), and
:func:`~ssomotion.evaluation.records.assemble` builds the same ``results.json`` from the
same records, bit for bit. torch runs one thread per process in each case
(:func:`run_records`), so the arithmetic is the same too.

Systems (:data:`~ssomotion.evaluation.systems.FULL_MODEL`,
:data:`~ssomotion.evaluation.systems.ABLATIONS`): the full model, then with ``ablations``
the base model alone, the control branch without semantic maps, no scene guidance, no foot
lock and the straight-line baseline (:mod:`ssomotion.evaluation.baselines`, one
deterministic sample per episode). How the samples of an episode are aggregated (``mean``,
``best``, ``both``) and what is written: :mod:`ssomotion.evaluation.records`.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np
import torch

from ssomotion.data.rotations import rot_z
from ssomotion.errors import SSOMotionError, ValueRangeError
from ssomotion.evaluation.benchmarks import benchmark_sets, open_test_corpus, with_corpus
from ssomotion.evaluation.episodes import EpisodeSet, InteractionEpisode, LocomotionEpisode, PredictionEpisode
from ssomotion.evaluation.jobs import (
    EpisodeItem,
    Job,
    PredictionJob,
    Room,
    RolloutJob,
    SceneCache,
    episode_items,
    interaction_job,
    locomotion_job,
    synthesize_together,
)
from ssomotion.evaluation.object_sdf import ObjectSDFCache
from ssomotion.evaluation.parallel import run_parallel, scene_groups
from ssomotion.evaluation.records import EpisodeRecord, EvalRun, assemble
from ssomotion.evaluation.scoring import Sample, Scored
from ssomotion.evaluation.systems import EvalConfig, ModelInfo, System, sample_seed
from ssomotion.model.guidance import body_points
from ssomotion.synthesis.api import Synthesizer
from ssomotion.synthesis.rollout import RolloutConfig
from ssomotion.threads import torch_threads


class Evaluation:
    """Runs the configured systems over episodes (see the module docstring)."""

    def __init__(self, synth: Synthesizer, config: EvalConfig, corpus=None):
        self.synth, self.config = synth, config
        self._corpora = {} if corpus is None else {(str(Path(corpus.root).resolve()), corpus.split): corpus}
        self.scenes = SceneCache(synth.body)
        self.object_sdfs = ObjectSDFCache()
        self._rooms: dict[int, Room] = {}

    # ------------------------------------------------------------------ jobs
    def job(self, episode) -> Job:
        """The job of one episode (plans it; an unplannable episode raises SSOMotionError)."""
        cfg = self.config.metrics
        if isinstance(episode, (LocomotionEpisode, InteractionEpisode)):
            measure = self.scenes.measure(episode.scene) if self.config.whole_motion else None
            if isinstance(episode, LocomotionEpisode):
                return locomotion_job(self.synth, self.scenes.get(episode.scene), episode, cfg, measure)
            return interaction_job(self.synth, self.scenes.get(episode.scene), episode, self.object_sdfs, cfg, measure)
        if isinstance(episode, PredictionEpisode):
            return self._prediction_job(episode)
        raise ValueRangeError(f"unknown episode type {type(episode).__name__}")

    def _prediction_job(self, episode: PredictionEpisode) -> PredictionJob:
        corpus = self._corpus_for(episode)
        part, row = corpus.locate(episode.index)
        if part != "paired":
            raise SSOMotionError(f"{episode.id}: window {episode.index} has no scene")
        anchor = corpus.anchor(row)  # canonical -> world: turn by the heading, move under the pelvis
        to_world = (rot_z(anchor.heading), np.array([anchor.pelvis[0], anchor.pelvis[1], 0.0]))
        return PredictionJob(self.synth, corpus[episode.index], self._room(corpus, row), to_world, episode.history,
                             episode.horizon, body_points(self.synth.body))

    def _corpus_for(self, episode: PredictionEpisode):
        """The corpus split an episode names (the one given to the run when it matches)."""
        key = (str(Path(episode.corpus_dir).resolve()), episode.split)
        if key not in self._corpora:
            from ssomotion.data.dataset import MotionCorpus

            self._corpora[key] = MotionCorpus(episode.corpus_dir, split=episode.split)
        return self._corpora[key]

    def _room(self, corpus, row: int) -> Room:
        from ssomotion.model.sdf import SceneSDF
        from ssomotion.synthesis.navigation import floor_height

        seed = int(corpus.paired["room_seed"][row])
        if seed not in self._rooms:
            occ = corpus.occupancy(row)
            self._rooms[seed] = Room(occ, SceneSDF.from_occupancy(occ), floor_height(occ))
        return self._rooms[seed]

    # ------------------------------------------------------------------ samples
    def rollout_config(self, system: System, episode_index: int) -> RolloutConfig:
        """``system``'s rollout settings on an episode, seeded for its place in its set."""
        seeds = [sample_seed(self.config.seed, episode_index, k) for k in range(self.config.samples)]
        return system.rollout_config(self.config.rollout, seeds)

    def samples(self, job: Job, system: System, episode_index: int) -> list[Sample]:
        """The motions of ``system`` on one episode: ``samples`` seeded samples (synthesized
        in one batched call), or the one baseline motion."""
        if system.is_baseline:
            return [Sample(job.baseline())]
        return job.synthesize(self.rollout_config(system, episode_index))

    def run_episode(self, task: str, index: int, episode, on_sample: Callable[[str], None] | None = None) -> EpisodeRecord:
        """Every system on one episode (``index``: its place in its set, which seeds its
        samples; nothing else does, so the record is the same whichever process runs it and
        whatever ran before). ``on_sample(system name)`` is called after each sample."""
        return self.run_group([(task, index, episode)], on_sample)[0]

    def run_group(self, items: Sequence[EpisodeItem], on_sample: Callable[[str], None] | None = None
                  ) -> list[EpisodeRecord]:
        """:meth:`run_episode` of episodes of one scene (the items of a
        :func:`~ssomotion.evaluation.parallel.scene_groups` group), each system's samples of
        all the rollout episodes in one batched rollout (:func:`~ssomotion.evaluation.jobs.synthesize_together`). A
        record's ``seconds``: its planning and scoring, and its share (by frames) of the
        rollouts it took part in."""
        records: list[EpisodeRecord | None] = [None] * len(items)
        jobs: dict[int, Job] = {}
        seconds: dict[int, float] = {}
        for pos, (task, index, episode) in enumerate(items):
            t0 = time.perf_counter()
            try:
                jobs[pos] = self.job(episode)
            except SSOMotionError as e:
                records[pos] = EpisodeRecord(task, index, episode.id, skipped=str(e),
                                             seconds=round(time.perf_counter() - t0, 3))
            seconds[pos] = time.perf_counter() - t0
        made: dict[int, dict[str, list[Sample]]] = {pos: {} for pos in jobs}
        for system in self.config.systems:
            together = [pos for pos, job in jobs.items() if isinstance(job, RolloutJob) and not system.is_baseline]
            if together:
                t0 = time.perf_counter()
                outs = synthesize_together([jobs[p] for p in together],
                                           [self.rollout_config(system, items[p][1]) for p in together])
                elapsed = time.perf_counter() - t0
                share = np.array([sum(len(s.params) for s in out) for out in outs], float)
                for pos, out, w in zip(together, outs, share / share.sum()):
                    made[pos][system.name] = out
                    seconds[pos] += w * elapsed
            for pos in [p for p in jobs if p not in together]:
                t0 = time.perf_counter()
                made[pos][system.name] = self.samples(jobs[pos], system, items[pos][1])
                seconds[pos] += time.perf_counter() - t0
        for pos, job in jobs.items():
            t0 = time.perf_counter()
            samples: dict[str, list[Scored]] = {}
            for system in self.config.systems:
                out = samples[system.name] = []
                for sample in made[pos][system.name]:
                    scored = job.score(sample)
                    # plain Python numbers: what a shard's JSON gives back, so a merge aggregates the same values
                    out.append(Scored({k: v.item() if isinstance(v, np.generic) else v
                                       for k, v in scored.metrics.items()}, scored.pelvis_xy))
                    if on_sample is not None:
                        on_sample(system.name)
            task, index, episode = items[pos]
            records[pos] = EpisodeRecord(task, index, episode.id, samples,
                                         seconds=round(seconds[pos] + time.perf_counter() - t0, 3))
        return records

    def forget(self, episode) -> None:
        """Let go of what was prepared for ``episode``'s scene (a worker that is done with a
        room; nothing for an episode without a scene)."""
        spec = getattr(episode, "scene", None)
        scene = self.scenes.forget(spec) if spec is not None else None
        if scene is not None:
            self.object_sdfs.forget(scene)

    def run_items(self, items: Sequence[EpisodeItem]) -> list[EpisodeRecord]:
        """The records of ``items`` (in their order), run here a scene at a time
        (:meth:`run_group` on each :func:`~ssomotion.evaluation.parallel.scene_groups`
        group, as a worker process runs them), one progress bar over all samples."""
        from tqdm.auto import tqdm

        records: list[EpisodeRecord | None] = [None] * len(items)
        per_episode = samples_per_episode(self.config)
        with tqdm(total=len(items) * per_episode, desc="evaluate", unit="sample", disable=not self.config.progress,
                  dynamic_ncols=True) as bar:
            for group in scene_groups(items):
                bar.set_postfix_str(items[group[0]][2].id)
                for pos, rec in zip(group, self.run_group([items[p] for p in group], lambda name: bar.update(1))):
                    if rec.skipped is not None:
                        tqdm.write(f"skipped {rec.id}: {rec.skipped}")
                        bar.update(per_episode)
                    records[pos] = rec
        return records

    def run(self, sets: Mapping[str, EpisodeSet]) -> EvalRun:
        """Run every episode of ``sets`` here and build the ``results.json`` object."""
        run = assemble(self.config, ModelInfo.of(self.synth), sets, self.run_items(episode_items(sets)))
        run.scenes = self.scenes
        return run


def samples_per_episode(config: EvalConfig) -> int:
    """Samples of all systems on one episode (the baseline has one)."""
    return sum(1 if s.is_baseline else config.samples for s in config.systems)


def run_records(synth: Synthesizer, config: EvalConfig, items: Sequence[EpisodeItem], workers: int = 1,
                corpus=None) -> tuple[list[EpisodeRecord], Evaluation | None]:
    """The records of ``items``, in their order: here (``workers`` 1; the :class:`Evaluation`
    is returned too, with its prepared scenes) or in ``workers`` processes
    (:mod:`ssomotion.evaluation.parallel`; each loads the checkpoint once). torch runs one
    thread per process either way, so both give the same numbers bit for bit."""
    if workers < 1:
        raise ValueRangeError(f"--workers must be >= 1, got {workers}")
    with torch_threads(1):  # many small ops: threads only contend; and the same arithmetic as a worker's
        if workers == 1 or len(items) <= 1:
            evaluation = Evaluation(synth, config, corpus)
            return evaluation.run_items(items), evaluation
        args = (str(synth.checkpoint), synth.body_model_path, dataclasses.replace(config, progress=False))
        return run_parallel(items, workers, init_worker, args, samples_per_episode(config), config.progress), None


def init_worker(checkpoint: str, smplx_dir: str | None, config: "EvalConfig") -> "Evaluation":
    """An evaluation worker's state (:func:`~ssomotion.evaluation.parallel.run_parallel`):
    torch on one thread, the checkpoint loaded once, an :class:`Evaluation`."""
    torch.set_num_threads(1)
    return Evaluation(Synthesizer(checkpoint, smplx_dir), config)


def evaluate(synth: Synthesizer, config: EvalConfig, sets: Mapping[str, EpisodeSet] | None = None, corpus=None,
             workers: int = 1) -> EvalRun:
    """Run ``config`` (on ``sets``, default :func:`~ssomotion.evaluation.benchmarks.benchmark_sets`) with a loaded model, here
    or in ``workers`` processes (the same results either way). Without a corpus the
    prediction benchmark uses the built-in one (:func:`~ssomotion.evaluation.benchmarks.with_corpus`)."""
    if corpus is None:
        config = with_corpus(config, progress=config.progress)
    if corpus is None and "prediction" in config.tasks and config.corpus is not None:
        corpus = open_test_corpus(config.corpus)
    sets = benchmark_sets(config, corpus) if sets is None else sets
    records, evaluation = run_records(synth, config, episode_items(sets), workers, corpus)
    run = assemble(config, ModelInfo.of(synth), sets, records)
    run.scenes = evaluation.scenes if evaluation is not None else None
    return run
