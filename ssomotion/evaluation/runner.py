"""Benchmark runs: the model (its ablations and a straight-line baseline) on every episode of
the requested benchmarks, scored with the official metrics and written as a report.

One run (:func:`evaluate`) goes through the benchmarks of an :class:`EvalConfig`:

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

Each scene is built once per :class:`~ssomotion.evaluation.episodes.SceneSpec` and prepared
once (:func:`prepare_scene_object`); each episode is planned once, and every system rolls
the same plan out with the same seeds: sample ``k`` of episode ``i`` uses
:func:`sample_seed` ``(seed, i, k)``. A system's K samples of an episode run as one batched
rollout (``num_samples = K``, ``sample_seeds`` = those seeds; the prediction round likewise
samples its K rows at once, one noise generator per row), in which each sample still goes
through the plan on its own: it stops when it itself is done, its time is its own and its
noise comes from its own seed alone, so sample k is the 1-sample rollout with seed
``sample_seed(seed, i, k)`` up to the float rounding of batched arithmetic.

The unit of work is one episode (:meth:`Evaluation.run_episode` -> :class:`EpisodeRecord`:
every system's samples, scored). A record depends only on the settings and the episode's
index in its set (the seeds above), never on the process that made it or on what ran
before, so the episodes can run here, in worker processes (``workers``,
:mod:`ssomotion.evaluation.parallel`) or in shards on several machines
(:mod:`ssomotion.evaluation.shards`), and :func:`assemble` builds the same ``results.json``
from the same records, bit for bit. torch runs one thread per process in each case
(:func:`run_records`), so the arithmetic is the same too.

Systems (:data:`FULL_MODEL`, :data:`ABLATIONS`): the full model, then with ``ablations``
the base model alone, the control branch without semantic maps, no scene guidance, no foot
lock and the straight-line baseline (:mod:`ssomotion.evaluation.baselines`, one deterministic sample per
episode).

Aggregation per episode over samples (:func:`aggregate_logs`): ``mean`` (every sample, as
DIMOS), ``best`` (the sample chosen by the official SSOMotion rule of the task, as the
SSOMotion scripts) or ``both`` (``best`` in the main table, ``mean`` as extra rows named
``"<system> [mean]"``, the baseline excepted). Prediction is always ``mean`` (the official
script averages every sample). :func:`write_outputs` writes ``results.json``,
``results.md``, ``samples.json`` (every sample's metrics) and the plots, atomically.
"""

from __future__ import annotations

import dataclasses
import math
import os
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any, Callable, Mapping, Protocol, Sequence

import numpy as np
import torch

from ssomotion.data.rotations import rot_z
from ssomotion.errors import SSOMotionError, ValueRangeError
from ssomotion.evaluation import baselines
from ssomotion.evaluation.episodes import (
    DEFAULT_LOCOMOTION,
    LOCOMOTION_ROOM_SEEDS,
    TASKS,
    EpisodeSet,
    InteractionEpisode,
    LocomotionEpisode,
    PredictionEpisode,
    SceneSpec,
    episode_surface,
    interaction_episodes,
    load_benchmark,
    locomotion_episodes,
    prediction_episodes_from_indices,
)
from ssomotion.evaluation.metrics import (
    DEFAULT_METRICS,
    SELECTIONS,
    MetricConfig,
    aggregate,
    interaction_metrics,
    locomotion_metrics,
    prediction_metrics,
)
from ssomotion.evaluation.object_sdf import ObjectSDF, ObjectSDFCache
from ssomotion.evaluation.parallel import run_parallel, scene_groups
from ssomotion.evaluation import whole_motion
from ssomotion.evaluation.whole_motion import SampleInfo
from ssomotion.io import file_sha256, save_json
from ssomotion.threads import torch_threads
from ssomotion.model.config import NUM_FRAMES, GuidanceConfig, SamplerConfig
from ssomotion.model.guidance import body_points
from ssomotion.occupancy import MODEL_PLANES
from ssomotion.scene.scene import Scene
from ssomotion.synthesis.api import SceneContext, Synthesizer, scene_context
from ssomotion.synthesis.config import DEFAULT_NAVIGATION
from ssomotion.synthesis.instructions import ObjectRef, Task
from ssomotion.synthesis.plan import PlannedTask
from ssomotion.synthesis.rollout import Rollout, RolloutConfig, Track

#: Benchmark names of the command line and the tasks each runs.
BENCHMARKS: Mapping[str, tuple[str, ...]] = {
    "locomotion": ("locomotion",), "interaction": ("sit", "lie"), "prediction": ("prediction",), "all": TASKS,
}
REPORTS: tuple[str, ...] = ("mean", "best", "both")
#: Agent radius name of the walkable map the locomotion penetration metric uses.
METRIC_MAP = "tight"


def tasks_of(benchmark: str) -> tuple[str, ...]:
    """The tasks of a benchmark name (``locomotion``, ``interaction``, ``prediction``, ``all``)."""
    if benchmark not in BENCHMARKS:
        raise SSOMotionError(f"unknown benchmark {benchmark!r}; choose one of {', '.join(BENCHMARKS)}")
    return BENCHMARKS[benchmark]


# =========================================================================== systems
@dataclass(frozen=True)
class System:
    """One row of the results: the model with some :class:`RolloutConfig` switches, or the
    straight-line baseline (``overrides`` None)."""

    name: str
    description: str
    overrides: Mapping[str, Any] | None = field(default_factory=dict)

    @property
    def is_baseline(self) -> bool:
        return self.overrides is None

    def rollout_config(self, base: RolloutConfig, seeds: int | Sequence[int]) -> RolloutConfig:
        """``base`` with this system's switches and one sample per seed (:func:`seeded`; an
        int: one sample, seeded by it)."""
        one = isinstance(seeds, (int, np.integer))
        return seeded(dataclasses.replace(base, **dict(self.overrides or {})), [seeds] if one else seeds)


def seeded(config: RolloutConfig, seeds: Sequence[int]) -> RolloutConfig:
    """``config`` with ``len(seeds)`` samples, sample k seeded by ``seeds[k]``."""
    seeds = tuple(int(s) for s in seeds)
    if not seeds:
        raise ValueRangeError("no seeds: at least one sample is needed")
    return dataclasses.replace(config, num_samples=len(seeds), seed=seeds[0], sample_seeds=seeds)


FULL_MODEL = System("ours", "full model: control branch with the tri-plane semantic occupancy maps, scene guidance on")
ABLATIONS: tuple[System, ...] = (
    System("no_control", "base model alone (RolloutConfig(use_control=False)): no scene maps, no direction hint",
           {"use_control": False}),
    System("no_semantics", "control branch with the semantic label maps zeroed (semantics=False)", {"semantics": False}),
    System("no_guidance", "full model without scene guidance (guidance=False)", {"guidance": False}),
    System("no_foot_lock", "full model without the foot-lock clean-up (foot_lock=False)", {"foot_lock": False}),
    System("straight_line", "baseline: the start pose slid straight to the goal at constant speed (locomotion, "
           "prediction) / interpolated to the planner's target pose (sit, lie); one sample per episode", None),
)


def sample_seed(seed: int, episode: int, sample: int) -> int:
    """The sampler seed of sample ``sample`` of episode ``episode`` (index in its set); the
    same for every system, so ablations see the same noise."""
    return int(np.random.SeedSequence([int(seed), int(episode), int(sample)]).generate_state(1)[0])


# =========================================================================== configuration
@dataclass(frozen=True)
class EvalConfig:
    """What one evaluation run does.

    Attributes:
        tasks: some of :data:`~ssomotion.evaluation.episodes.TASKS` (see :func:`tasks_of`).
        samples: samples per episode per model system (official: 10).
        report: ``mean``, ``best`` or ``both`` (see the module docstring).
        episodes: evaluate only the first N episodes of each task (None: all).
        ablations: also run :data:`ABLATIONS`.
        seed: seeds the samples (:func:`sample_seed`); the episodes are the benchmark's own.
        corpus: the corpus folder of the prediction benchmark (its ``test`` split); None:
            the built-in corpus, built once into the cache (:func:`with_corpus`).
        benchmark_dir: read the episode lists from here (:func:`~ssomotion.evaluation.episodes.load_benchmark`)
            instead of generating the procedural benchmark.
        rollout: rollout settings (steps, rounds ...); samples and their seeds are set per
            system and episode (:func:`seeded`).
        metrics: metric thresholds.
        progress: show tqdm bars.
        whole_motion: also score every walk / sit / lie sample with the whole-motion figures
            (:mod:`ssomotion.evaluation.whole_motion`: every frame's penetration, pelvis
            speed and acceleration, timeouts, the final facing and seat), beside the paper's
            metrics; the gates need them.
    """

    tasks: tuple[str, ...]
    samples: int = 10
    report: str = "both"
    episodes: int | None = None
    ablations: bool = False
    seed: int = 0
    corpus: Path | None = None
    benchmark_dir: Path | None = None
    rollout: RolloutConfig = RolloutConfig()
    metrics: MetricConfig = DEFAULT_METRICS
    progress: bool = True
    whole_motion: bool = False

    def __post_init__(self) -> None:
        bad = [t for t in self.tasks if t not in TASKS]
        if not self.tasks or bad:
            raise ValueRangeError(f"evaluation tasks must be some of {', '.join(TASKS)}, got {list(self.tasks)}")
        if self.samples < 1:
            raise ValueRangeError(f"--samples must be >= 1, got {self.samples}")
        if self.report not in REPORTS:
            raise ValueRangeError(f"--report must be one of {', '.join(REPORTS)}, got {self.report!r}")
        if self.episodes is not None and self.episodes < 1:
            raise ValueRangeError(f"--episodes must be >= 1, got {self.episodes}")
        if self.rollout.steps < 1 or self.rollout.extra_rounds < 0:
            raise ValueRangeError(f"--steps must be >= 1 and --extra-rounds >= 0, "
                                  f"got {self.rollout.steps}, {self.rollout.extra_rounds}")

    @property
    def systems(self) -> tuple[System, ...]:
        return (FULL_MODEL,) + (ABLATIONS if self.ablations else ())


# =========================================================================== episodes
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


# =========================================================================== scenes
def prepare_scene_object(scene: Scene, body) -> SceneContext:
    """A :class:`SceneContext` of an in-memory scene: voxelised, then prepared by
    :func:`ssomotion.synthesis.api.scene_context` (as a scene file is)."""
    from ssomotion.occupancy import voxelize

    return scene_context(scene, voxelize(scene), body)


class SceneCache:
    """Each :class:`SceneSpec` built and prepared once."""

    def __init__(self, body):
        self.body = body
        self._contexts: dict[SceneSpec, SceneContext] = {}
        self._measures: dict[SceneSpec, Any] = {}

    def get(self, spec: SceneSpec) -> SceneContext:
        if spec not in self._contexts:
            self._contexts[spec] = prepare_scene_object(spec.build(), self.body)
        return self._contexts[spec]

    def measure(self, spec: SceneSpec):
        """The :class:`~ssomotion.penetration.PenetrationMeasure` of the scene of ``spec``."""
        if spec not in self._measures:
            from ssomotion.penetration import PenetrationMeasure

            ctx = self.get(spec)
            self._measures[spec] = PenetrationMeasure.of_scene(ctx.occ, ctx.scene)
        return self._measures[spec]

    @property
    def scenes(self) -> dict[SceneSpec, Scene]:
        return {spec: ctx.scene for spec, ctx in self._contexts.items()}

    def forget(self, spec: SceneSpec) -> Scene | None:
        """Let go of the scene of ``spec`` (its context and measure); the scene, or None."""
        self._measures.pop(spec, None)
        ctx = self._contexts.pop(spec, None)
        return None if ctx is None else ctx.scene

    def context_of(self, scene: Scene) -> SceneContext:
        """The context prepared for ``scene`` (one of :attr:`scenes`)."""
        for ctx in self._contexts.values():
            if ctx.scene is scene:
                return ctx
        raise KeyError(scene.name)


@dataclass(frozen=True)
class Room:
    """A corpus room prepared for a prediction round: its occupancy, SDF and floor."""

    occ: Any
    sdf: Any
    floor_z: float


# =========================================================================== scoring
def posed(body, params: np.ndarray, chunk: int = 128) -> tuple[np.ndarray, np.ndarray]:
    """``(T, 55, 3)`` joints and ``(T, V, 3)`` vertices of ``params (T, 69)``, float64."""
    joints, verts = [], []
    with torch.no_grad():
        for s in range(0, len(params), chunk):
            out = body(torch.as_tensor(np.asarray(params[s : s + chunk], np.float32)))
            joints.append(out.joints.cpu().numpy())
            verts.append(out.vertices.cpu().numpy())
    return np.concatenate(joints).astype(np.float64), np.concatenate(verts).astype(np.float64)


@dataclass(frozen=True)
class Sample:
    """One synthesised motion ``params (T, 69)`` and what the rollout said of it."""

    params: np.ndarray
    info: SampleInfo = SampleInfo()


#: ``figures(joints (T, 55, 3), vertices (T, V, 3), info) -> {name: value}``: the
#: whole-motion figures of a sample (:mod:`ssomotion.evaluation.whole_motion`), or None.
Figures = Callable[[np.ndarray, np.ndarray, SampleInfo], Mapping[str, float]]


@dataclass(frozen=True)
class Scored:
    """One sample's metrics and its pelvis path ``(T, 2)`` (for the locomotion maps)."""

    metrics: dict[str, float]
    pelvis_xy: np.ndarray | None


def _with_figures(metrics: dict[str, float], figures: Figures | None, j, v, info: SampleInfo) -> dict[str, float]:
    """The paper's metrics, then the whole-motion figures (when asked for) beside them."""
    return metrics if figures is None else {**metrics, **figures(j, v, info)}


def score_locomotion(body, sample: Sample, goal, walkable, config: MetricConfig, figures: Figures | None = None) -> Scored:
    j, v = posed(body, sample.params)
    return Scored(_with_figures(locomotion_metrics(j, v, goal, walkable, config), figures, j, v, sample.info), j[:, 0, :2])


@dataclass(frozen=True)
class InsideBounds:
    """An object SDF queried only inside the object's bounding box (``+inf`` elsewhere):
    the same penetration, since a point outside the box cannot be inside the object, at a
    fraction of the cost for a body that is mostly away from it."""

    sdf: ObjectSDF

    def __call__(self, points: np.ndarray) -> np.ndarray:
        p = np.asarray(points, np.float64).reshape(-1, 3)
        lo, hi = self.sdf.bounds
        near = np.all((p >= lo) & (p <= hi), axis=1)
        out = np.full(len(p), np.inf)
        if near.any():
            out[near] = self.sdf(p[near])
        return out


def score_interaction(body, sample: Sample, sdf, goal, config: MetricConfig, surface: np.ndarray | None = None,
                      figures: Figures | None = None) -> Scored:
    j, v = posed(body, sample.params)
    return Scored(_with_figures(interaction_metrics(j, v, sdf, goal, config, surface), figures, j, v, sample.info),
                  j[:, 0, :2])


def score_prediction(body, sample: Sample, gt: tuple[np.ndarray, np.ndarray]) -> Scored:
    j, v = posed(body, sample.params[: len(gt[0])])
    return Scored(prediction_metrics(j, gt[0], v, gt[1]), j[:, 0, :2])


# =========================================================================== jobs
class Job(Protocol):
    """One episode, ready for any system: ``synthesize(config) -> [Sample]`` (one motion
    per sample of ``config``, seeded by ``config.seeds``: a system's samples, in one batched
    call), ``baseline() -> (T, 69)`` and ``score(sample) -> Scored``."""

    def synthesize(self, config: RolloutConfig) -> list[Sample]: ...

    def baseline(self) -> np.ndarray: ...

    def score(self, sample: Sample) -> Scored: ...


def new_rollout(synth: Synthesizer, ctx: SceneContext, tracks: Sequence[Track], config: RolloutConfig) -> Rollout:
    """The batched :class:`Rollout` of ``tracks`` in a scene (:meth:`Rollout.of_tracks`),
    set up as :meth:`Synthesizer.rollout` sets one up (the scene SDF only when guided)."""
    return Rollout.of_tracks(synth.model, synth.diffusion, synth.body, ctx.occ, tracks, config,
                             sdf=ctx.sdf if config.guidance else None, floor_z=ctx.floor_z)


@dataclass
class RolloutJob:
    """A locomotion / sit / lie episode: its plan, start pose, scorer and baseline."""

    synth: Synthesizer
    ctx: SceneContext
    plan: list[PlannedTask]
    start_params: np.ndarray
    scorer: Callable[[Sample], Scored]
    straight: Callable[[], np.ndarray]

    def synthesize(self, config: RolloutConfig) -> list[Sample]:
        """One rollout sample ``(T_k, 69)`` per sample of ``config`` (one batched
        :class:`Rollout`; each sample as long as it itself ran), with its timeouts and actions."""
        return synthesize_together([self], [config])[0]

    def baseline(self) -> np.ndarray:
        return self.straight()

    def score(self, sample: Sample) -> Scored:
        return self.scorer(sample)


def _settings(config: RolloutConfig) -> RolloutConfig:
    """``config`` without its samples and seeds."""
    return dataclasses.replace(config, num_samples=1, seed=0, sample_seeds=None)


def synthesize_together(jobs: Sequence[RolloutJob], configs: Sequence[RolloutConfig]) -> list[list[Sample]]:
    """``[[Sample] per seed of configs[i]] per jobs[i]``: the samples of several episodes of
    one scene from one batched rollout (:meth:`Rollout.of_tracks`, a track per sample, each
    seeded by its own seed): a round of many samples costs less per sample than rounds of
    few, and every sample is the one its episode gets alone (up to float rounding of
    batched arithmetic). The jobs share their synthesizer and scene, and their configs
    differ in their samples and seeds only."""
    if len(jobs) != len(configs) or not jobs:
        raise ValueRangeError(f"synthesize_together needs one config per job, got {len(jobs)} jobs, {len(configs)} configs")
    first, base = jobs[0], _settings(configs[0])
    for job, config in zip(jobs, configs):
        if job.synth is not first.synth or job.ctx is not first.ctx or _settings(config) != base:
            raise ValueRangeError("jobs rolled out together must share their synthesizer, scene and settings")
    tracks = [Track(job.plan, job.start_params, seed) for job, config in zip(jobs, configs) for seed in config.seeds]
    result = new_rollout(first.synth, first.ctx, tracks, configs[0]).run()
    samples = [Sample(result.sample(k), SampleInfo(bool(result.sample_timeouts[k]),
                                                   tuple(result.sample_actions[k][: int(result.lengths[k])])))
               for k in range(len(tracks))]
    ends = np.cumsum([c.num_samples for c in configs])
    return [samples[e - c.num_samples:e] for c, e in zip(configs, ends)]


def _rows(x: torch.Tensor, n: int) -> torch.Tensor:
    """``x (1, ...)`` repeated to ``(n, ...)``."""
    return x.repeat(n, *([1] * (x.dim() - 1)))


def _start(episode) -> tuple[float, float, float]:
    """``(x, y, heading_deg)`` of an episode's start."""
    return float(episode.start[0]), float(episode.start[1]), math.degrees(episode.heading)


def locomotion_job(synth: Synthesizer, ctx: SceneContext, episode: LocomotionEpisode, config: MetricConfig,
                   measure=None) -> RolloutJob:
    """Walk from the episode's start to its goal point (with a penetration ``measure`` of the
    scene, scored with the whole-motion figures too)."""
    x, y, h = _start(episode)
    goal = tuple(float(g) for g in episode.goal)
    plan = ctx.planner.plan([Task("walk", goal, f"walk to {goal[0]:.3f} {goal[1]:.3f}")], (x, y, h))
    walkable = ctx.planner.navigator.map(METRIC_MAP)
    return RolloutJob(synth, ctx, plan, ctx.planner.standing((x, y), h),
                      partial(score_locomotion, synth.body, goal=goal, walkable=walkable, config=config,
                              figures=None if measure is None else partial(
                                  whole_motion.locomotion_figures, measure=measure, fps=config.fps)),
                      partial(baselines.straight_walk, synth.body, (x, y), goal, ctx.floor_z, fps=config.fps))


def interaction_job(synth: Synthesizer, ctx: SceneContext, episode: InteractionEpisode, sdfs: ObjectSDFCache,
                    config: MetricConfig, measure=None) -> RolloutJob:
    """Sit / lie on the episode's seat / surface of its object from its start (the planner
    walks there first); scored against that surface (``surface_dist``) and the object's SDF
    (with a penetration ``measure`` of the scene, with the whole-motion figures too).

    A seat found in the SSO of a scene without instance ids (``instance`` -1) is the
    planner's SSO object of its label nearest the episode's target, and its SDF is that of
    the scene's faces of the label inside the object's box."""
    x, y, h = _start(episode)
    part = (float(episode.target[0]), float(episode.target[1]))  # the episode's seat, not the one nearest the start
    if episode.instance >= 0:
        instance, category = int(episode.instance), episode.category
        sdf = InsideBounds(sdfs.get(ctx.scene, instance))
    else:
        obj = sso_object(ctx, episode)
        instance, category = obj.instance, obj.category
        sdf = InsideBounds(sdfs.get_in_box(ctx.scene, ctx.scene.vocabulary.id_of(episode.category), obj.bbox))
    task = Task(episode.action, ObjectRef(instance, category, part), f"{episode.action} on #{instance}")
    plan = ctx.planner.plan([task], (x, y, h))
    start = ctx.planner.standing((x, y), h)
    polygon = episode_surface(ctx.scene, episode)
    figures = None
    if measure is not None:
        surface = whole_motion.Surface(polygon, float(episode.target[2]),
                                       None if episode.facing is None else np.asarray(episode.facing, float))
        figures = partial(whole_motion.interaction_figures, episode.action, measure=measure, fps=config.fps,
                          surface=surface)
    return RolloutJob(synth, ctx, plan, start,
                      partial(score_interaction, synth.body, sdf=sdf, goal=episode.target, config=config,
                              surface=polygon, figures=figures),
                      partial(baselines.straight_interaction, start, plan, fps=config.fps))


def sso_object(ctx: SceneContext, episode: InteractionEpisode):
    """The planner's object (found in the SSO) that an SSO seat episode sits / lies on: of
    the episode's label, the one whose box is nearest its target in the plane."""
    from ssomotion.synthesis.objects import point_gap

    found = [o for o in ctx.planner.catalog if o.category == episode.category]
    if not found:
        raise SSOMotionError(f"{episode.id}: the scene has no {episode.category} object to {episode.action} on")
    return min(found, key=lambda o: point_gap(np.asarray(o.bbox, float), episode.target[:2]))


@dataclass
class PredictionJob:
    """One held-out corpus window: predict its frames from the first ``history`` ones.

    Everything is in the window's canonical frame (its first frame's body frame);
    ``to_world`` ``(R (3, 3), t (3,))`` maps it to the room (for the scene guidance).
    """

    synth: Synthesizer
    item: Mapping[str, np.ndarray]
    room: Room
    to_world: tuple[np.ndarray, np.ndarray]
    history: int
    horizon: int
    points: Any
    truth: tuple[np.ndarray, np.ndarray] = field(init=False)

    def __post_init__(self) -> None:
        frames = len(self.item["motion"])
        if not 1 <= self.history < self.horizon <= min(frames, NUM_FRAMES):
            raise ValueRangeError(f"prediction needs 1 <= history < horizon <= {min(frames, NUM_FRAMES)}, "
                                  f"got {self.history}, {self.horizon}")
        j, v = posed(self.synth.body, self.item["motion"][: self.horizon])
        self.truth = (j, v)

    def batch(self, semantics: bool, rows: int = 1) -> dict[str, torch.Tensor]:
        """The model inputs of the round, ``rows`` times (one row per sample): the window's
        action, direction hint and maps; the history frames as joint hints."""
        h, s = self.history, NUM_FRAMES
        hint = np.zeros((1, s, 22, 3), np.float32)
        hint_mask = np.zeros((1, s, 22), bool)
        hint[0, :h] = self.item["joints"][:h]
        hint_mask[0, :h] = True
        batch = {
            "action": torch.tensor([int(self.item["action"])]),
            "joint_hint": torch.as_tensor(hint), "joint_hint_mask": torch.as_tensor(hint_mask),
            "dir_hint": torch.as_tensor(np.asarray(self.item["dir_hint"], np.float32)[None]),
            "scene_valid": torch.ones(1),
        }
        for p in MODEL_PLANES:
            batch[f"{p}_depth"] = torch.as_tensor(self.item[f"{p}_depth"][None])
            batch[f"{p}_rgb"] = torch.as_tensor(self.item[f"{p}_rgb"][None])
            label = torch.as_tensor(self.item[f"{p}_label"][None])
            batch[f"{p}_label"] = label if semantics else torch.zeros_like(label)
        return {k: _rows(v, rows) for k, v in batch.items()}

    def guidance(self, batch: Mapping[str, torch.Tensor]):
        from ssomotion.model.guidance import GuidanceTargets, SceneGuidance

        b = len(batch["action"])
        r, t = (_rows(torch.as_tensor(np.asarray(a, np.float32))[None], b) for a in self.to_world)
        hint, mask = batch["joint_hint"], batch["joint_hint_mask"]
        targets = GuidanceTargets(action=batch["action"], hint=hint, hint_mask=mask, xy_hint=torch.zeros_like(hint),
                                  xy_hint_mask=torch.zeros_like(mask), sdf=self.room.sdf, to_world=(r, t),
                                  floor_z=torch.full((b,), float(self.room.floor_z)))
        return SceneGuidance(GuidanceConfig(), self.points, targets)

    def synthesize(self, config: RolloutConfig) -> list[Sample]:
        """``[(30, 69)]`` one sampled round (canonical frame) per sample of ``config``, all in
        one batch: row k's noise comes from its own generator, seeded by ``config.seeds[k]``."""
        seeds = config.seeds
        k = len(seeds)
        batch = self.batch(config.semantics, k)
        known = torch.zeros(k, NUM_FRAMES, self.item["motion"].shape[-1])
        known[:, : self.history] = torch.as_tensor(self.item["motion"][: self.history])
        known_mask = torch.zeros(k, NUM_FRAMES, dtype=torch.bool)
        known_mask[:, : self.history] = True
        model = self.synth.model
        with torch.no_grad():
            cond = model.encode_conditions(batch)
        guidance = self.guidance(batch) if config.guidance else None
        steps = self.synth.diffusion.denoise(model, cond, SamplerConfig(steps=config.steps), known=known, known_mask=known_mask,
                                             guidance=guidance, generator=[torch.Generator().manual_seed(int(s)) for s in seeds],
                                             use_control=config.use_control)
        last = None
        for last in steps:
            pass
        return [Sample(x) for x in last.x_prev.detach().cpu().numpy()]

    def baseline(self) -> np.ndarray:
        pelvis = self.truth[0][0, 0, :2]
        return baselines.straight_prediction(self.item["motion"][0], pelvis, np.asarray(self.item["goal"])[:2], self.horizon)

    def score(self, sample: Sample) -> Scored:
        return score_prediction(self.synth.body, sample, self.truth)


# =========================================================================== the run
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
        index: its index in the task's episode set (seeds its samples, :func:`sample_seed`).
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
    """What :func:`evaluate` produced: ``results`` (the ``results.json`` object), the sample
    logs ``{task: {system: SampleLog}}``, the episode sets, the prepared scenes (None when
    the episodes ran elsewhere: worker processes, shards) and the episode records."""

    results: dict[str, Any]
    logs: dict[str, dict[str, SampleLog]]
    episode_sets: dict[str, EpisodeSet]
    scenes: SceneCache | None = None
    records: list[EpisodeRecord] = field(default_factory=list)


@dataclass(frozen=True)
class ModelInfo:
    """The checkpoint of a run, as ``results.json`` and the shards record it."""

    checkpoint: str
    name: str
    sha256: str
    model: str
    body: str

    @classmethod
    def of(cls, synth: Synthesizer) -> "ModelInfo":
        path = Path(synth.checkpoint)
        return cls(str(path), path.name, file_sha256(path), synth.describe(), synth.body.describe())

    def to_json(self) -> dict[str, str]:
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> "ModelInfo":
        return cls(**{f.name: str(d[f.name]) for f in dataclasses.fields(cls)})


#: One unit of work: ``(task, index in its set, episode)``.
EpisodeItem = tuple[str, int, Any]


def episode_items(sets: Mapping[str, EpisodeSet]) -> list[EpisodeItem]:
    """Every ``(task, index, episode)`` of ``sets`` in run order (tasks in order, then
    episodes)."""
    return [(task, i, e) for task, s in sets.items() for i, e in enumerate(s.episodes)]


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
        all the rollout episodes in one batched rollout (:func:`synthesize_together`). A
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


def evaluate(synth: Synthesizer, config: EvalConfig, sets: Mapping[str, EpisodeSet] | None = None, corpus=None,
             workers: int = 1) -> EvalRun:
    """Run ``config`` (on ``sets``, default :func:`benchmark_sets`) with a loaded model, here
    or in ``workers`` processes (the same results either way). Without a corpus the
    prediction benchmark uses the built-in one (:func:`with_corpus`)."""
    if corpus is None:
        config = with_corpus(config, progress=config.progress)
    if corpus is None and "prediction" in config.tasks and config.corpus is not None:
        corpus = open_test_corpus(config.corpus)
    sets = benchmark_sets(config, corpus) if sets is None else sets
    records, evaluation = run_records(synth, config, episode_items(sets), workers, corpus)
    run = assemble(config, ModelInfo.of(synth), sets, records)
    run.scenes = evaluation.scenes if evaluation is not None else None
    return run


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
    :data:`METRIC_MAP`): the prepared one when ``scenes`` has it, else made afresh from the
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
