"""What a run evaluates: the systems, each a :class:`System` (a row of the results: the
model with some :class:`~ssomotion.synthesis.rollout.RolloutConfig` switches, or the
straight-line baseline): :data:`FULL_MODEL`, then with ``ablations`` :data:`ABLATIONS` (the
base model alone, the control branch without semantic maps, no scene guidance, no foot lock
and the straight-line baseline of :mod:`ssomotion.evaluation.baselines`, one deterministic
sample per episode); their seeds (sample ``k`` of episode ``i`` uses :func:`sample_seed`
``(seed, i, k)``, the same for every system; :func:`seeded` gives a rollout config those
samples); the run's settings (:class:`EvalConfig`, reports :data:`REPORTS`) and the
checkpoint it records (:class:`ModelInfo`, as ``results.json`` and the shards do).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from ssomotion.errors import ValueRangeError
from ssomotion.evaluation.episodes import TASKS
from ssomotion.evaluation.metrics import DEFAULT_METRICS, MetricConfig
from ssomotion.io import file_sha256
from ssomotion.synthesis.api import Synthesizer
from ssomotion.synthesis.rollout import RolloutConfig


REPORTS: tuple[str, ...] = ("mean", "best", "both")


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
        tasks: some of :data:`~ssomotion.evaluation.episodes.TASKS` (see :func:`~ssomotion.evaluation.benchmarks.tasks_of`).
        samples: samples per episode per model system (official: 10).
        report: ``mean``, ``best`` or ``both`` (see :mod:`ssomotion.evaluation.records`).
        episodes: evaluate only the first N episodes of each task (None: all).
        ablations: also run :data:`ABLATIONS`.
        seed: seeds the samples (:func:`sample_seed`); the episodes are the benchmark's own.
        corpus: the corpus folder of the prediction benchmark (its ``test`` split); None:
            the built-in corpus, built once into the cache (:func:`~ssomotion.evaluation.benchmarks.with_corpus`).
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
