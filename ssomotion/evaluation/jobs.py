"""The work units of a run and the jobs made of them: an :data:`EpisodeItem`
``(task, index in its set, episode)`` (:func:`episode_items`, in run order) becomes a
:class:`Job`, one episode ready for any system: a :class:`RolloutJob` (locomotion,
:func:`locomotion_job`; sit / lie, :func:`interaction_job`: its plan, standing start pose,
scorer and straight-line baseline, the systems' samples of one scene's episodes rolled out
in one batch by :func:`synthesize_together`, a track per sample seeded by its own seed) or a
:class:`PredictionJob` (one held-out corpus window: its ``(30, 69)`` round predicted from its
first ``history`` frames, in the window's canonical frame). The scenes are built and
prepared once per :class:`~ssomotion.evaluation.scenes.SceneSpec` (:class:`SceneCache`,
:func:`prepare_scene_object`), a corpus room once per room seed (:class:`Room`: its
occupancy, SDF and floor height, metres).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from functools import partial
from typing import Any, Callable, Mapping, Protocol, Sequence

import numpy as np
import torch

from ssomotion.errors import SSOMotionError, ValueRangeError
from ssomotion.evaluation import baselines
from ssomotion.evaluation import whole_motion
from ssomotion.evaluation.episodes import EpisodeSet, InteractionEpisode, LocomotionEpisode, episode_surface
from ssomotion.evaluation.metrics import MetricConfig
from ssomotion.evaluation.object_sdf import ObjectSDFCache
from ssomotion.evaluation.scenes import SceneSpec
from ssomotion.evaluation.scoring import (
    METRIC_MAP,
    InsideBounds,
    Sample,
    Scored,
    posed,
    score_interaction,
    score_locomotion,
    score_prediction,
)
from ssomotion.evaluation.whole_motion import SampleInfo
from ssomotion.model.config import NUM_FRAMES, GuidanceConfig, SamplerConfig
from ssomotion.model.inputs import ModelInput, round_input
from ssomotion.model.scene_encoder import scene_map_keys
from ssomotion.scene.scene import Scene
from ssomotion.synthesis.api import SceneContext, Synthesizer, scene_context
from ssomotion.synthesis.instructions import ObjectRef, Task
from ssomotion.synthesis.plan import PlannedTask
from ssomotion.synthesis.rollout import Rollout, RolloutConfig, Track


#: One unit of work: ``(task, index in its set, episode)``.
EpisodeItem = tuple[str, int, Any]


def episode_items(sets: Mapping[str, EpisodeSet]) -> list[EpisodeItem]:
    """Every ``(task, index, episode)`` of ``sets`` in run order (tasks in order, then
    episodes)."""
    return [(task, i, e) for task, s in sets.items() for i, e in enumerate(s.episodes)]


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

    def inputs(self, semantics: bool, rows: int = 1) -> ModelInput:
        """The model inputs of the round, ``rows`` times (one row per sample): the window's
        action, direction hint and maps; the history frames as joint hints and as known
        (in-painted) frames."""
        h, s = self.history, NUM_FRAMES
        motion = self.item["motion"]
        hint = np.zeros((1, s, 22, 3), np.float32)
        hint_mask = np.zeros((1, s, 22), bool)
        hint[0, :h] = self.item["joints"][:h]
        hint_mask[0, :h] = True
        known = np.zeros((1, s, motion.shape[-1]), np.float32)
        known[0, :h] = motion[:h]
        known_mask = np.zeros((1, s), bool)
        known_mask[0, :h] = True
        maps = {k: self.item[k][None] for k in scene_map_keys()}
        one = round_input([int(self.item["action"])], hint, hint_mask, np.asarray(self.item["dir_hint"], np.float32)[None],
                          maps, known, known_mask, semantics=semantics)
        return one.rows(rows)

    def guidance(self, inputs: ModelInput):
        from ssomotion.model.guidance import GuidanceTargets, SceneGuidance

        b = inputs.batch_size
        r, t = (_rows(torch.as_tensor(np.asarray(a, np.float32))[None], b) for a in self.to_world)
        targets = GuidanceTargets.from_input(inputs, sdf=self.room.sdf, to_world=(r, t),
                                             floor_z=torch.full((b,), float(self.room.floor_z)))
        return SceneGuidance(GuidanceConfig(), self.points, targets)

    def synthesize(self, config: RolloutConfig) -> list[Sample]:
        """``[(30, 69)]`` one sampled round (canonical frame) per sample of ``config``, all in
        one batch: row k's noise comes from its own generator, seeded by ``config.seeds[k]``."""
        seeds = config.seeds
        k = len(seeds)
        inputs = self.inputs(config.semantics, k)
        guidance = self.guidance(inputs) if config.guidance else None
        steps = self.synth.diffusion.denoise(self.synth.model, inputs, SamplerConfig(steps=config.steps), guidance=guidance,
                                             generator=[torch.Generator().manual_seed(int(s)) for s in seeds],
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
