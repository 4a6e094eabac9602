"""Long-term rollout: rounds of S = 30 frames with H = 5 history frames.

Each round re-anchors the body frame at the first history frame, computes the local SSO
maps there, the direction hint and joint hints, samples with the control branch (and
scene guidance), and blends the overlap into the history (translation linearly,
rotations by slerp, weights ``linspace(0, 1, H + 2)[1:-1]``). Sub-tasks switch when done
(walk: pelvis within 0.05 m of the goal in xy; sit / lie: pelvis within tolerance of the
target pose), with a cap on rounds per task. When every task is done, each sample's stance
feet are planted (:mod:`ssomotion.synthesis.footlock`, ours; ``RolloutConfig.foot_lock``)
and its sit / lie frames refined as a whole (:mod:`ssomotion.synthesis.refine`, ours;
``RolloutConfig.refine``).

With ``num_samples = K > 1`` each sample goes through the plan on its own (its own task,
rounds against that task's cap, reached / timeout decided from its own motion, its own
noise generator, seeded by :attr:`RolloutConfig.seeds`); each round batches the samples
still running (possibly on different tasks), and a sample that has finished its last task
drops out. So sample k of a K-sample rollout is the 1-sample rollout seeded with its seed
(up to float rounding of batched arithmetic), and its length is its own.

The samples may also follow different plans from different starts in the same scene
(:meth:`Rollout.of_tracks`, one :class:`Track` each): an evaluation rolls out all of a
room's episodes in one batch, whose rounds cost less per sample than small ones. The
clean-ups after the rounds (foot lock, refinement) are batched over the samples too,
each with the result it gets alone.

:class:`Rollout` is an iterator of events (:mod:`ssomotion.synthesis.events`:
:class:`RoundStarted`, :class:`DenoiseStepEvent`, :class:`RoundDone`, :class:`TaskSwitched`,
:class:`Finished`; :meth:`Rollout.paths` gives the plan's :class:`PathPlanned`) so the viewer
can show everything live and cancel between steps by simply no longer iterating.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from typing import Iterator, Sequence

import numpy as np
import torch

from ssomotion.body.motion import Motion, body_frame
from ssomotion.body.rotations import slerp_axis_angle
from ssomotion.conventions import (
    DEFAULT_STEPS, HISTORY_FRAMES, MOTION_DIM, NUM_BODY_JOINTS, POSE_DIM, ROUND_FRAMES, TRANSL,
)
from ssomotion.errors import ValueRangeError
from ssomotion.model.config import ACTIONS, FPS, HINT_DIM, GuidanceConfig, SamplerConfig
from ssomotion.model.diffusion import GaussianDiffusion
from ssomotion.model.inputs import ModelInput, round_input
from ssomotion.occupancy import MODEL_PLANES, BodyFrame, SceneOccupancy, triplane_fast
from ssomotion.synthesis.events import (
    DenoiseStepEvent, Event, Finished, PathPlanned, RolloutResult, RoundDone, RoundStarted, TaskSwitched,
)
from ssomotion.synthesis.despike import DespikeConfig, despike
from ssomotion.synthesis.footlock import FootLockConfig, lock_feet_all
from ssomotion.synthesis.offsets import inertialise, land, rise_frames, turn_to
from ssomotion.synthesis.plan import PlannedTask
from ssomotion.synthesis.refine import RefineConfig, refine_all
from ssomotion.synthesis.smooth import SmoothConfig, smooth_path, task_ends
from ssomotion.synthesis.solid import furniture_sdf
from ssomotion.threads import torch_threads


@dataclass(frozen=True)
class RolloutConfig:
    """Rollout numbers (facts file: Long-term rollout).

    Attributes:
        round_frames: S, frames per round (the model's clip length).
        history: H, history frames carried into each round (and blended).
        walk_tolerance: a walk is done when the pelvis is this close to its goal in xy, m.
        pose_tolerance: a sit / lie is done when the pelvis is this close to the target's, m.
        extra_rounds: rounds allowed beyond the planned duration before a task times out.
        target_reach: give the target pose as the known last frame (and its joints as that
            frame's joint hints) once the pelvis is within this xy distance of it (sit / lie),
            metres; covers the 0.6-1.0 m approach pose.
        hint_clip: direction hints are clipped to this norm (official: 1 m).
        steps: denoising steps per round (respaced).
        guidance: scene guidance on (DIP) or off.
        guidance_via: where its gradient is taken, overriding the guidance config's
            :attr:`GuidanceConfig.via` (``x0``: this step's prediction, the default there;
            ``model``: the official extra denoiser pass); None keeps the config's.
        num_samples: K, samples rolled out side by side (best-of-k evaluation); each runs
            through the plan on its own (see the module docstring).
        seed: seeds the sampler's noise (of sample 0, and of the others unless
            ``sample_seeds`` is given; see :attr:`seeds`).
        use_control: run the control branch (off: the base model alone, no scene).
        semantics: feed the semantic maps (off: label maps zeroed, the paper's appendix
            ablation "without spatial semantic information").
        sample_seeds: one seed per sample (K of them), or None: see :attr:`seeds`.
        inpaint_min_t: the history (and a target pose given as the last frame) is written into
            the predicted x0 while t >= this (official: 50). In-painting down to 0 keeps the
            history exact, but the shipped model's first new frame then jumps away from it
            (up to 16 cm) and the gate foot contact was lower (0.943 against 0.959 with the
            foot lock, 4 rooms x 2 samples), so the official value stays the default.
        smooth_path: first take the acceleration spikes out of each finished sample's
            pelvis path (*ours*, :mod:`ssomotion.synthesis.smooth`: translation only, the
            start, walk ends and targets pinned; the first frames after the standing start
            and the round boundaries reached 66-90 m/s^2 without it); with ``refine``, once
            more after it over the sit / lie frames only.
        foot_lock: plant the stance feet of each finished sample in its walk frames (*ours*,
            :mod:`ssomotion.synthesis.footlock`; leg angles only, the path is unchanged; the
            start pose's ``history`` frames are kept as given).
        despike: before the other passes and after them, rebuild the frames where a foot
            jumps faster than :attr:`DespikeConfig.max_foot_speed` from their neighbours
            (*ours*, :mod:`ssomotion.synthesis.despike`; the start pose's frames kept).
        refine: after the foot lock, refine each finished sample's sit / lie frames as a
            whole through forward kinematics against the furniture, the floor, jumps and the
            target pose (*ours*, :mod:`ssomotion.synthesis.refine`; walk frames unchanged).
        interaction_guidance: sit and lie rounds get the scene guidance too (its per-step
            guidance and final iterations, per :class:`GuidanceConfig`). Off by default
            (*ours*): with ``land`` and ``refine`` doing the sitting, the guidance's pushes
            only threw the sit frames about (flagship sits, seeds 5-7: pelvis 2.8-4.5 m/s,
            feet 0.06-0.11 m under the floor, up to 0.17 m in the sofa with them; 2.4 m/s,
            0.06 m, 0.07 m without). Stand-ups and walks keep theirs.
        boundary: how a round joins its history: ``inertialise`` (*ours*, the default: the
            history stays exact and the offset of the round's own version of its last frame
            decays over ``inertia_frames`` new frames, :func:`~ssomotion.synthesis.offsets.inertialise`)
            or ``blend`` (official: linear / slerp blend over the H overlap frames). Measured on
            the shipped model: the sofa sit's worst frame under the floor 0.05 m (blend: 0.10,
            at the walk -> sit boundary), the lie's first-frame pelvis speed 2.98 m/s (blend
            3.34); a demo walk's foot contact 0.97 with 3 frames, 0.95 with 10, 0.87 with
            20 (blend 0.99: the decaying offset slides the stance foot). 8 since the
            foot-speed gate: with 3 the legs swung through the offset in 3 frames, a foot
            crossing the floor at 7.6-9.1 m/s at each round boundary of the flagship walk
            (the gate allows 7; synthetic walks swing at up to 5.4); with 8, at most 4.2.
        land: a sit / lie round that ends its task's planned duration with the target pose
            given ends exactly in it (*ours*: the offset rises over its last ``land_frames``
            frames, :func:`~ssomotion.synthesis.offsets.land`), and a walk to an approach
            pose that reaches its spot turns to the approach heading over its last
            ``turn_frames`` frames (:func:`~ssomotion.synthesis.offsets.turn_to`), so the
            sit starts with its back to the seat; the foot lock makes the feet step through
            that turn (:func:`~ssomotion.synthesis.footlock.turn_steps`).
    """

    round_frames: int = ROUND_FRAMES
    history: int = HISTORY_FRAMES
    walk_tolerance: float = 0.05
    pose_tolerance: float = 0.10
    extra_rounds: int = 3
    target_reach: float = 1.2
    hint_clip: float = 1.0
    steps: int = DEFAULT_STEPS
    guidance: bool = True
    guidance_via: str | None = None
    num_samples: int = 1
    seed: int = 0
    use_control: bool = True
    semantics: bool = True
    sample_seeds: tuple[int, ...] | None = None
    inpaint_min_t: int = 50
    smooth_path: bool = True
    foot_lock: bool = True
    refine: bool = True
    despike: bool = True
    interaction_guidance: bool = False
    boundary: str = "inertialise"
    inertia_frames: int = 8
    land: bool = True
    land_frames: int = 20
    turn_frames: int = 20

    @property
    def seeds(self) -> tuple[int, ...]:
        """``(K,)`` each sample's noise seed: ``sample_seeds`` when given, else ``seed`` for
        sample 0 (so a 1-sample rollout is seeded as always) and
        ``SeedSequence([seed, k]).generate_state(1)[0]`` for sample k > 0."""
        if self.num_samples < 1:
            raise ValueRangeError(f"num_samples must be >= 1, got {self.num_samples}")
        if self.sample_seeds is not None:
            if len(self.sample_seeds) != self.num_samples:
                raise ValueRangeError(f"sample_seeds: expected {self.num_samples} seeds (one per sample), "
                                      f"got {len(self.sample_seeds)}")
            return tuple(int(x) for x in self.sample_seeds)
        if self.num_samples > 1 and self.seed < 0:
            raise ValueRangeError(f"seed must be >= 0 with several samples, got {self.seed}")
        return (int(self.seed),) + tuple(int(np.random.SeedSequence([int(self.seed), k]).generate_state(1)[0])
                                         for k in range(1, self.num_samples))

    @property
    def blend_weights(self) -> np.ndarray:
        """``(H,)`` weights of the new round over the overlap: ``linspace(0, 1, H + 2)[1:-1]``."""
        return np.linspace(0.0, 1.0, self.history + 2)[1:-1]


# --------------------------------------------------------------------------- rollout
@dataclass(frozen=True)
class Track:
    """One sample of a multi-plan rollout (:meth:`Rollout.of_tracks`): its ``plan``, its
    ``start_params (69,)`` world start pose and its noise ``seed``."""

    plan: Sequence[PlannedTask]
    start_params: np.ndarray
    seed: int


@dataclass
class Rollout:
    """Roll ``plan`` out from ``start_params`` in a scene.

    Args:
        model: an :class:`~ssomotion.model.denoiser.SSOMotionModel` (eval mode).
        diffusion: its :class:`GaussianDiffusion`.
        body: the :class:`~ssomotion.body.BodyModel` the model was trained with.
        occ: the scene's occupancy (maps are taken from it).
        plan: planned tasks (:func:`~ssomotion.synthesis.plan.plan_tasks`).
        start_params: ``(69,)`` the start pose in the world.
        sdf: scene SDF for the penetration guidance (None: no penetration term).
        floor_z: floor height for the foot-contact guidance and the foot lock.
        guidance_config: the scene guidance's terms and steps.
        foot_lock_config: the foot lock's settings (used when ``config.foot_lock``).
        refine_config: the interaction refinement's settings (used when ``config.refine``).
        smooth_config: the pelvis-path smoothing's settings (used when ``config.smooth_path``).
        despike_config: the foot-spike repair's settings (used when ``config.despike``).
        tracks: per sample its own plan, start and seed (:meth:`of_tracks`); None: every
            sample rolls ``plan`` out from ``start_params``, seeded by ``config.seeds``.
    """

    model: object
    diffusion: GaussianDiffusion
    body: object
    occ: SceneOccupancy
    plan: Sequence[PlannedTask]
    start_params: np.ndarray
    config: RolloutConfig = field(default_factory=RolloutConfig)
    sdf: object | None = None
    floor_z: float = 0.0
    guidance_config: GuidanceConfig = field(default_factory=GuidanceConfig)
    foot_lock_config: FootLockConfig = field(default_factory=FootLockConfig)
    refine_config: RefineConfig = field(default_factory=RefineConfig)
    smooth_config: SmoothConfig = field(default_factory=SmoothConfig)
    despike_config: DespikeConfig = field(default_factory=DespikeConfig)
    tracks: Sequence[Track] | None = None

    def __post_init__(self) -> None:
        if self.config.history >= self.config.round_frames:
            raise ValueRangeError("history must be shorter than a round")
        if self.tracks is None:
            self._tracks = [Track(self.plan, self.start_params, seed) for seed in self.config.seeds]
        else:
            if len(self.tracks) != self.config.num_samples:
                raise ValueRangeError(f"{len(self.tracks)} tracks for {self.config.num_samples} samples")
            self._tracks = list(self.tracks)
        for tr in self._tracks:
            if not tr.plan:
                raise ValueRangeError("nothing to roll out: the plan has no tasks")
            p = np.asarray(tr.start_params, np.float64).reshape(-1)
            if p.shape != (MOTION_DIM,) or not np.isfinite(p).all():
                raise ValueRangeError("start pose must be 69 finite numbers (orient 3, body pose 63, translation 3)")

    @classmethod
    def of_tracks(cls, model, diffusion, body, occ, tracks: Sequence[Track], config: RolloutConfig = RolloutConfig(),
                  **kwargs) -> "Rollout":
        """One batched rollout of ``tracks`` (each its own plan, start and seed) in one
        scene; ``config.num_samples`` and its seeds are the tracks'; ``kwargs`` as for the
        constructor (sdf, floor_z, the clean-ups' configs)."""
        if not tracks:
            raise ValueRangeError("nothing to roll out: no tracks")
        config = dataclasses.replace(config, num_samples=len(tracks), sample_seeds=tuple(int(t.seed) for t in tracks))
        return cls(model, diffusion, body, occ, tracks[0].plan, tracks[0].start_params, config, tracks=tuple(tracks),
                   **kwargs)

    # ------------------------------------------------------------------ public
    def __iter__(self) -> Iterator[Event]:
        return self.events()

    def paths(self) -> Iterator[PathPlanned]:
        """The planned walks' paths: one :class:`PathPlanned` per task with a path, per sample,
        on the floor (``floor_z``). Not part of :meth:`events` (the plan is known before the
        rollout starts); :meth:`~ssomotion.synthesis.api.Synthesizer.events` yields them first."""
        for k, spec in enumerate(self._tracks):
            for i, task in enumerate(spec.plan):
                if task.path is not None:
                    pts = np.asarray(task.path.waypoints, np.float64).reshape(-1, 2)
                    yield PathPlanned(np.column_stack([pts, np.full(len(pts), float(self.floor_z))]), i, k)

    def run(self) -> RolloutResult:
        """Run to the end without looking at the events."""
        for ev in self.events():
            if isinstance(ev, Finished):
                return ev.result
        raise RuntimeError("rollout ended without a result")  # pragma: no cover

    def events(self) -> Iterator[Event]:
        cfg = self.config
        h, new_frames = cfg.history, cfg.round_frames - cfg.history
        tracks = [_Track(i, np.repeat(np.asarray(spec.start_params, np.float64)[None], h, 0),  # (H, 69)
                         torch.Generator().manual_seed(int(spec.seed)), [spec.plan[0].action] * h, [0] * h, spec.plan)
                  for i, spec in enumerate(self._tracks)]
        for tr in tracks:
            yield from self._advance(tr)
        rnd = 0
        while running := [tr for tr in tracks if tr.task < len(tr.plan)]:
            new, started, steps, target_known = self._round(rnd, running)
            yield started
            yield from steps
            x = new.pop().astype(np.float64)  # (R, S, 69) the final world motion of the round
            joined = self._join(np.stack([tr.motion[-h:] for tr in running]), x)  # (R, S, 69)
            for tr, b, known in zip(running, joined, target_known):
                task = tr.plan[tr.task]
                if cfg.land:
                    b = self._land(tr, task, b, known)
                tr.motion = np.concatenate([tr.motion[:-h], b])
                tr.actions += [task.action] * new_frames
                tr.tasks += [tr.task] * new_frames
                tr.rounds += 1
            yield RoundDone(rnd, running[0].task, _padded([tr.motion for tr in tracks]).astype(np.float32),
                            cfg.round_frames, cfg.history)
            rnd += 1
            for tr in running:
                yield from self._advance(tr)
        with torch_threads(1):  # small ops: one thread is faster (ssomotion.threads)
            self._post_passes(tracks, cfg)
        yield Finished(self._result(tracks, rnd))

    def _post_passes(self, tracks: Sequence["_Track"], cfg: "RolloutConfig") -> None:
        """The whole-motion passes after the last round, in place on each track's motion:
        the foot spikes rebuilt, the pelvis path smoothed, the walk feet locked, the
        interactions refined, the refinement's moves smoothed, and the spikes rebuilt again."""
        self._despike(tracks, cfg)
        if cfg.smooth_path:
            for tr in tracks:
                tr.motion = smooth_path(tr.motion, task_ends(tr.tasks), FPS, self.smooth_config)
        if cfg.foot_lock:
            active = [np.isin(np.asarray(tr.actions), self.foot_lock_config.actions) for tr in tracks]
            for a in active:  # the start pose's frames (the first round's history) stay as given
                a[: cfg.history] = False
            locked = lock_feet_all(self.body, [tr.motion for tr in tracks], self.floor_z, self.foot_lock_config, active,
                                   furniture_sdf(self.occ), [tr.turns for tr in tracks])
            for tr, m in zip(tracks, locked):
                tr.motion = m.astype(np.float64)
        if cfg.refine:
            refined = refine_all(self.body, [tr.motion for tr in tracks], [tr.actions for tr in tracks],
                                 [tr.tasks for tr in tracks], [tr.plan for tr in tracks], furniture_sdf(self.occ),
                                 self.floor_z, self.refine_config)
            for tr, m in zip(tracks, refined):
                tr.motion = m.astype(np.float64)
        if cfg.smooth_path and cfg.refine:  # the refinement's moves, smoothed with every other frame kept
            for tr in tracks:
                keep = np.flatnonzero(~np.isin(np.asarray(tr.actions), INTERACTIONS))
                tr.motion = smooth_path(tr.motion, sorted({*task_ends(tr.tasks), *keep.tolist()}), FPS, self.smooth_config)
        self._despike(tracks, cfg)

    def _despike(self, tracks: Sequence["_Track"], cfg: "RolloutConfig") -> None:
        """Rebuild the frames where a foot jumps (:func:`~ssomotion.synthesis.despike.despike`),
        the start pose's ``history`` frames kept as given."""
        if not cfg.despike:
            return
        for tr in tracks:
            fixed = np.zeros(len(tr.motion), bool)
            fixed[: cfg.history] = True
            tr.motion = despike(self.body, tr.motion, self.despike_config, fixed)

    def _advance(self, tr: "_Track") -> Iterator[TaskSwitched]:
        """Move sample ``tr`` past its current task when that is over: reached at its last
        frame (after at least one round) or out of rounds (a timeout; a task with a cap of
        0 rounds times out before any). One :class:`TaskSwitched` per task left."""
        while tr.task < len(tr.plan):
            task = tr.plan[tr.task]
            reached = tr.rounds > 0 and self._reached(task, tr.motion[-1])
            if not reached and tr.rounds < self._cap(task):
                return
            if not reached:
                tr.timeouts.append(tr.task)
            nxt = tr.task + 1 if tr.task + 1 < len(tr.plan) else None
            after = tr.plan[nxt] if nxt is not None else None
            yield TaskSwitched(tr.task, nxt, "reached" if reached else "timeout", tr.index,
                               after.action if after is not None else "", after.task.text if after is not None else "")
            tr.task, tr.rounds = tr.task + 1, 0

    def _cap(self, task: PlannedTask) -> int:
        """Rounds ``task`` may run: its planned frames in rounds, plus ``extra_rounds``."""
        cfg = self.config
        return math.ceil(task.frames / (cfg.round_frames - cfg.history)) + cfg.extra_rounds

    @staticmethod
    def _result(tracks: Sequence["_Track"], rounds: int) -> RolloutResult:
        return RolloutResult(
            params=_padded([tr.motion for tr in tracks]).astype(np.float32),
            lengths=np.array([len(tr.motion) for tr in tracks], np.int64),
            sample_actions=tuple(tuple(str(a) for a in row) for row in _padded([np.asarray(tr.actions) for tr in tracks])),
            sample_tasks=_padded([np.asarray(tr.tasks, np.int64) for tr in tracks]),
            sample_timeouts=tuple(tuple(tr.timeouts) for tr in tracks),
            rounds=rounds,
        )

    # ------------------------------------------------------------------ one round
    def _round(self, rnd: int, running: Sequence["_Track"]):
        """Prepare and (lazily) sample one round of the ``running`` samples (R of them).
        Returns ``(holder, started, steps, target_known)``: the steps generator fills
        ``holder`` with the ``(R, S, 69)`` world motion when it finishes; ``target_known
        (R,) bool`` says which rows were given their target pose as the last frame."""
        h = self.config.history
        anchors, hist_c, hist_j, to_can = [], [], [], []
        for tr in running:
            clip = Motion(tr.motion[-h:].astype(np.float32))  # (H, 69) world history
            joints = clip.joints(self.body).astype(np.float64)  # (H, 22, 3)
            r, t = body_frame(joints[0])
            to_can.append((r, t))
            anchors.append(BodyFrame.from_joints(joints[0]))
            hist_c.append(clip.transformed(r, t, self.body).params)
            hist_j.append(joints @ r.T + t)  # the same rigid move as the params: (H, 22, 3) canonical
        maps = [triplane_fast(self.occ, f) for f in anchors]
        tasks = [tr.plan[tr.task] for tr in running]
        rounds_left = [self._cap(task) - tr.rounds for task, tr in zip(tasks, running)]
        inputs = self._inputs(tasks, to_can, hist_c, hist_j, maps, rounds_left, [tr.motion[-1] for tr in running])
        samples = tuple(tr.index for tr in running)
        offset = len(running[0].motion) if rnd > 0 else 0  # round 0 rewrites the H start frames
        started = RoundStarted(rnd, running[0].task, tasks[0].action, anchors[0], maps[0], samples, offset)
        holder: list[np.ndarray] = []
        known = inputs.known_mask[:, -1].numpy().copy()  # (R,) the target pose given as the last frame
        return holder, started, self._steps(rnd, inputs, to_can, [tr.gen for tr in running], samples, holder), known

    def _inputs(self, tasks: Sequence[PlannedTask], to_can, hist_c, hist_j, maps, rounds_left: Sequence[int],
                last: Sequence[np.ndarray]) -> ModelInput:
        """The model inputs of one round: row i is a sample on ``tasks[i]``, with its
        canonical frame ``to_can[i] = (R, t)``, history ``hist_c[i] (H, 69)`` and its joints
        ``hist_j[i] (H, 22, 3)`` (canonical), its maps, the rounds it has left on its task and
        its last world frame ``last[i] (69,)``; the known frames (``known (R, S, 69)`` /
        ``known_mask (R, S)``) are the history and, near a sit / lie target, its pose."""
        cfg = self.config
        s, h = cfg.round_frames, cfg.history
        b = len(tasks)
        known = np.zeros((b, s, MOTION_DIM), np.float32)
        known_mask = np.zeros((b, s), bool)
        hint = np.zeros((b, s, 22, 3), np.float32)
        hint_mask = np.zeros((b, s, 22), bool)
        dir_hint = np.zeros((b, HINT_DIM), np.float32)
        for i, task in enumerate(tasks):
            r, t = to_can[i]
            known[i, :h] = hist_c[i]
            known_mask[i, :h] = True
            hist_joints = hist_j[i]  # (H, 22, 3) canonical
            hint[i, :h] = hist_joints
            hint_mask[i, :h] = True
            carrot = self._walk_carrot(task, r, t, hist_joints[0]) if task.action == "walk" else None
            goal_c = self._goal_joints(task, r, t, hist_joints[0], carrot)  # (22, 3) canonical
            d = goal_c - hist_joints[0]
            dir_hint[i] = clip_norm(d, cfg.hint_clip).reshape(-1)
            pelvis_xy = last[i][TRANSL][:2]  # rough current position (translation)
            if task.action in ("sit", "lie") and task.goal_params is not None:
                dist = np.linalg.norm(task.goal_params[TRANSL][:2] - pelvis_xy)
                if dist < cfg.target_reach or rounds_left[i] <= 1:
                    tgt = Motion(task.goal_params[None].astype(np.float32)).transformed(r, t, self.body)
                    known[i, s - 1] = tgt.params[0]
                    known_mask[i, s - 1] = True
                    hint[i, s - 1] = tgt.joints(self.body)[0]
                    hint_mask[i, s - 1] = True
            elif task.action == "walk":
                hint[i, s - 1, 0] = carrot
                hint_mask[i, s - 1, 0] = True
        planes = {}
        for p in MODEL_PLANES:
            planes[f"{p}_depth"] = np.stack([m[p].depth for m in maps])
            planes[f"{p}_rgb"] = np.stack([m[p].rgb for m in maps])
            planes[f"{p}_label"] = np.stack([m[p].label for m in maps]).astype(np.int64)
        return round_input([ACTIONS.index(task.action) for task in tasks], hint, hint_mask, dir_hint, planes,
                           known, known_mask, semantics=cfg.semantics)

    def _goal_joints(self, task: PlannedTask, r: np.ndarray, t: np.ndarray, current: np.ndarray,
                     carrot: np.ndarray | None) -> np.ndarray:
        """``(22, 3)`` the task's goal in the canonical frame: the target pose's joints for a
        sit / lie / stand-up with a known end pose; for a walk this round's pelvis goal
        ``carrot`` (:meth:`_walk_carrot`, None for other actions: the point of the planned path
        one round ahead, so the hint follows the path around furniture the way the official
        rollout steers by its waypoints, instead of pointing through it at the final goal),
        repeated for every joint (official: pelvis only for walking); else the pelvis goal
        (xy at the current height)."""
        if task.goal_params is not None and task.action != "walk":
            g = Motion(task.goal_params[None].astype(np.float32)).transformed(r, t, self.body).joints(self.body)[0]
            return g.astype(np.float64)
        if task.action == "walk":
            goal = carrot
        else:
            goal = np.array([task.goal_xy[0], task.goal_xy[1], 0.0]) @ r.T + t
            goal[2] = current[0, 2]
        return np.repeat((goal - current[0])[None], 22, 0) + current[0]

    def _walk_carrot(self, task: PlannedTask, r, t, current: np.ndarray) -> np.ndarray:
        """Pelvis target one round ahead along the planned path (canonical frame)."""
        cfg = self.config
        speed = task.path.length / max(task.duration, 1e-6) if task.path is not None else 1.0
        ahead = speed * (cfg.round_frames - 1) / FPS
        cur_world = (current[0] - t) @ r  # canonical -> world
        point = _point_along(task.path.waypoints if task.path is not None else np.array([task.goal_xy]), cur_world[:2], ahead)
        w = np.array([point[0], point[1], 0.0]) @ r.T + t
        w[2] = current[0, 2]
        return w

    def _steps(self, rnd: int, inputs: ModelInput, to_can, generators: Sequence[torch.Generator], samples: tuple[int, ...],
               holder: list) -> Iterator[DenoiseStepEvent]:
        cfg = self.config
        guidance = self._guidance(inputs, to_can) if cfg.guidance else None
        sampler = SamplerConfig(steps=cfg.steps, inpaint_min_t=cfg.inpaint_min_t)
        steps = self.diffusion.denoise(self.model, inputs, sampler, guidance=guidance, generator=generators,
                                       use_control=cfg.use_control)
        to_world = functools.partial(self._to_world, to_can=to_can)
        last = None
        while True:
            with torch.no_grad():  # per step, so the consumer never runs with grad mode changed
                st = next(steps, None)
            if st is None:
                break
            last = st
            yield DenoiseStepEvent(rnd, st.index, cfg.steps, st.t, st.x_t, st.x0,
                                   None if st.guidance_loss is None else st.guidance_loss.numpy(), to_world, samples)
        holder.append(self._to_world(last.x_prev, to_can))

    def _guidance(self, inputs: ModelInput, to_can):
        from ssomotion.model.guidance import GuidanceTargets, SceneGuidance, body_points

        b = inputs.batch_size
        rs = torch.tensor(np.stack([r.T for r, _ in to_can]), dtype=torch.float32)  # canonical -> world rotation
        ts = torch.tensor(np.stack([-(r.T @ t) for r, t in to_can]), dtype=torch.float32)
        targets = GuidanceTargets.from_input(inputs, sdf=self.sdf, to_world=(rs, ts), floor_z=torch.full((b,), float(self.floor_z)))
        cfg = self.guidance_config
        if self.config.guidance_via is not None and cfg.via != self.config.guidance_via:
            cfg = dataclasses.replace(cfg, via=self.config.guidance_via)
        refined = ACTIONS
        if not self.config.interaction_guidance:
            cfg = dataclasses.replace(cfg, step_actions=tuple(a for a in cfg.step_actions if a not in INTERACTIONS))
            refined = tuple(a for a in ACTIONS if a not in INTERACTIONS)
        return SceneGuidance(cfg, body_points(self.body), targets, refine_actions=refined)

    def _to_world(self, x: torch.Tensor, to_can) -> np.ndarray:
        """``(B, S, 69)`` canonical motion -> world (each sample by its own anchor)."""
        x = x.detach().cpu().numpy()
        out = np.empty_like(x)
        for i, (r, t) in enumerate(to_can):
            out[i] = Motion(x[i]).transformed(r.T, -(r.T @ t), self.body).params
        return out

    # ------------------------------------------------------------------ helpers
    def _join(self, history: np.ndarray, new: np.ndarray) -> np.ndarray:
        """``(B, S, 69)``: round ``new`` joined to ``history (B, H, 69)`` (its frames ``< H``
        are the history's place in the motion) by :attr:`RolloutConfig.boundary`."""
        cfg = self.config
        if cfg.boundary == "blend":
            return self._blend(history, new)[:, -cfg.round_frames:]
        if cfg.boundary != "inertialise":
            raise ValueRangeError(f"rollout boundary must be 'inertialise' or 'blend', got {cfg.boundary!r}")
        h = cfg.history
        out = np.stack([inertialise(hist[-1], x, h, cfg.inertia_frames) for hist, x in zip(history, new)])
        out[:, :h] = history
        return out

    def _land(self, tr: "_Track", task: PlannedTask, joined: np.ndarray, target_known: bool) -> np.ndarray:
        """``(S, 69)`` this round of sample ``tr`` (``joined``, its first H frames the
        history) landed on its task's end (:attr:`RolloutConfig.land`): a sit / lie round
        given its target at the end of the task's planned rounds ends in the target pose; a
        walk to an approach pose that reaches its spot turns to the approach heading. Only
        the new frames move."""
        cfg = self.config
        h = cfg.history
        new = joined[h:]
        if task.action in INTERACTIONS and task.goal_params is not None and target_known:
            planned = math.ceil(task.frames / (cfg.round_frames - h))
            if tr.rounds + 1 >= planned:
                new = land(new, np.asarray(task.goal_params, np.float64), cfg.land_frames)
        elif task.action == "walk" and task.target is not None and task.goal_heading_deg is not None:
            last = Motion(new[-1:].astype(np.float32)).joints(self.body)[0]
            if np.linalg.norm(last[0, :2] - task.goal_xy) <= cfg.walk_tolerance:
                heading = BodyFrame.from_joints(last).heading_deg
                new = turn_to(new, task.goal_heading_deg, heading, cfg.turn_frames)
                end = len(tr.motion) - h + len(joined)  # the motion's length once this round is in
                frames = rise_frames(len(new), cfg.turn_frames)
                tr.turns.append((end - frames, end, (task.goal_heading_deg - heading + 180.0) % 360.0 - 180.0))
        return np.concatenate([joined[:h], new])

    def _blend(self, motion: np.ndarray, new: np.ndarray) -> np.ndarray:
        """Blend ``new (B, S, 69)`` into ``motion (B, T, 69)`` over the H overlap frames."""
        h = self.config.history
        w = self.config.blend_weights  # (H,)
        old = motion[:, -h:]
        nw = new[:, :h]
        rot = slerp_axis_angle(torch.as_tensor(old[..., :POSE_DIM].reshape(*old.shape[:2], NUM_BODY_JOINTS, 3)),
                               torch.as_tensor(nw[..., :POSE_DIM].reshape(*nw.shape[:2], NUM_BODY_JOINTS, 3)),
                               torch.as_tensor(np.broadcast_to(w[None, :, None], (old.shape[0], h, NUM_BODY_JOINTS)).copy())).numpy()
        trans = (1 - w)[None, :, None] * old[..., TRANSL] + w[None, :, None] * nw[..., TRANSL]
        blended = np.concatenate([rot.reshape(*old.shape[:2], POSE_DIM), trans], -1)
        return np.concatenate([motion[:, :-h], blended, new[:, h:]], axis=1)

    def _reached(self, task: PlannedTask, frame: np.ndarray) -> bool:
        """Is ``task`` done at the world pose ``frame (69,)`` (a sample's last frame)?"""
        last = Motion(frame[None].astype(np.float32)).joints(self.body)[0]
        if task.action == "walk":
            return bool(np.linalg.norm(last[0, :2] - task.goal_xy) <= self.config.walk_tolerance)
        if task.goal_params is not None:
            goal = Motion(task.goal_params[None].astype(np.float32)).joints(self.body)[0]
            return bool(np.linalg.norm(last[0] - goal[0]) <= self.config.pose_tolerance)
        return True


@dataclass(eq=False)
class _Track:
    """One sample's progress through the plan.

    Attributes:
        index: the sample's index (its row of the result).
        motion: ``(T_i, 69) float64`` its world motion so far.
        gen: its noise generator.
        actions, tasks: action name / task index of each of its frames.
        timeouts: the tasks it timed out on.
        turns: its turns in place (``(start, end, degrees)`` frames of :attr:`motion`, see
            :func:`~ssomotion.synthesis.footlock.turn_steps`), where the foot lock steps.
        plan: its planned tasks.
        task: the task it is on (``len(plan)``: finished).
        rounds: rounds it has run on that task.
    """

    index: int
    motion: np.ndarray
    gen: torch.Generator
    actions: list[str]
    tasks: list[int]
    plan: Sequence[PlannedTask]
    timeouts: list[int] = field(default_factory=list)
    turns: list[tuple[int, int, float]] = field(default_factory=list)
    task: int = 0
    rounds: int = 0


#: The actions the landing, the refinement and ``interaction_guidance`` are about.
INTERACTIONS: tuple[str, ...] = ("sit", "lie")


def _padded(rows: Sequence[np.ndarray]) -> np.ndarray:
    """``(B, T, ...)`` the arrays ``(T_i, ...)`` stacked, each padded to the longest T by
    repeating its last row."""
    longest = max(len(r) for r in rows)
    return np.stack([np.concatenate([r, np.repeat(r[-1:], longest - len(r), 0)]) for r in rows])


def clip_norm(d: np.ndarray, limit: float = 1.0, eps: float = 1e-6) -> np.ndarray:
    """Per-row norm clipping of ``d (..., 3)``: ``(min(|d|, limit) + eps) / (|d| + eps) * d``."""
    n = np.linalg.norm(d, axis=-1, keepdims=True)
    return (np.minimum(n, limit) + eps) / (n + eps) * d


def _point_along(points: np.ndarray, here: np.ndarray, ahead: float) -> np.ndarray:
    """The point ``ahead`` metres further along the polyline ``points (K, 2)`` than the
    point of it nearest ``here``; the last point when the polyline ends sooner."""
    pts = np.asarray(points, np.float64).reshape(-1, 2)
    if len(pts) == 1:
        return pts[0]
    seg = pts[1:] - pts[:-1]
    seg_len = np.linalg.norm(seg, axis=1)
    u = np.clip(((here - pts[:-1]) * seg).sum(1) / np.maximum(seg_len ** 2, 1e-12), 0, 1)
    proj = pts[:-1] + u[:, None] * seg
    k = int(np.argmin(np.linalg.norm(proj - here, axis=1)))
    remaining = ahead
    pos, idx = proj[k], k
    while idx < len(seg):
        left = np.linalg.norm(pts[idx + 1] - pos)
        if remaining <= left:
            return pos + (pts[idx + 1] - pos) / max(left, 1e-12) * remaining
        remaining -= left
        pos, idx = pts[idx + 1], idx + 1
    return pts[-1]
