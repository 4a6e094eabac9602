"""Long-term rollout: rounds of S = 30 frames with H = 5 history frames.

Each round re-anchors the body frame at the first history frame, computes the local SSO
maps there, the direction hint and joint hints, samples with the control branch (and
scene guidance), and blends the overlap into the history (translation linearly,
rotations by slerp, weights ``linspace(0, 1, H + 2)[1:-1]``). Sub-tasks switch when done
(walk: pelvis within 0.05 m of the goal in xy; sit / lie: pelvis within tolerance of the
target pose), with a cap on rounds per task.

:class:`Rollout` is an iterator of events (:class:`RoundStarted`, :class:`DenoiseStepEvent`,
:class:`RoundDone`, :class:`TaskSwitched`, :class:`Finished`) so the viewer can show
everything live and cancel between steps by simply no longer iterating.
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
from ssomotion.errors import ValueRangeError
from ssomotion.model.config import ACTIONS, HINT_DIM, GuidanceConfig, SamplerConfig
from ssomotion.model.diffusion import GaussianDiffusion
from ssomotion.occupancy import MODEL_PLANES, BodyFrame, SceneOccupancy, TriPlaneMaps, triplane_fast
from ssomotion.synthesis.plan import PlannedTask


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
        guidance_via: where its gradient is taken (:attr:`GuidanceConfig.via`): ``x0`` (this
            step's prediction; default) or ``model`` (the official extra denoiser pass).
        num_samples: parallel samples (best-of-k evaluation).
        seed: seeds the sampler's noise.
        use_control: run the control branch (off: the base model alone, no scene).
        semantics: feed the semantic maps (off: label maps zeroed, the paper's appendix
            ablation "without spatial semantic information").
    """

    round_frames: int = 30
    history: int = 5
    walk_tolerance: float = 0.05
    pose_tolerance: float = 0.10
    extra_rounds: int = 3
    target_reach: float = 1.2
    hint_clip: float = 1.0
    steps: int = 50
    guidance: bool = True
    guidance_via: str = GuidanceConfig.via
    num_samples: int = 1
    seed: int = 0
    use_control: bool = True
    semantics: bool = True

    @property
    def blend_weights(self) -> np.ndarray:
        """``(H,)`` weights of the new round over the overlap: ``linspace(0, 1, H + 2)[1:-1]``."""
        return np.linspace(0.0, 1.0, self.history + 2)[1:-1]


# --------------------------------------------------------------------------- events
@dataclass(frozen=True)
class RoundStarted:
    round: int
    task_index: int
    action: str
    frame: BodyFrame  # anchor of sample 0
    maps: TriPlaneMaps  # sample 0's maps at the anchor


@dataclass(frozen=True, eq=False)
class DenoiseStepEvent:
    """One denoising step. ``x_t`` / ``x0`` are ``(B, S, 69)`` in the world frame, converted
    from the model's canonical frame only when read (most consumers never look)."""

    round: int
    step: int
    num_steps: int
    t: int
    x_t_canonical: torch.Tensor
    x0_canonical: torch.Tensor
    guidance_loss: np.ndarray | None
    to_world: object = field(repr=False, default=None)

    @property
    def x_t(self) -> np.ndarray:
        return self.to_world(self.x_t_canonical)

    @property
    def x0(self) -> np.ndarray:
        return self.to_world(self.x0_canonical)


@dataclass(frozen=True)
class RoundDone:
    round: int
    task_index: int
    params: np.ndarray  # (B, T, 69) motion so far, world


@dataclass(frozen=True)
class TaskSwitched:
    task_index: int
    next_index: int | None
    reason: str  # "reached" or "timeout"


@dataclass(frozen=True)
class RolloutResult:
    """The rolled-out motion.

    Attributes:
        params: ``(B, T, 69) float32`` world motion of each sample.
        actions: ``(T,)`` action name per frame; ``tasks`` ``(T,) int`` task index per frame.
        timeouts: indices of tasks that hit the round cap.
        rounds: rounds run.
    """

    params: np.ndarray
    actions: tuple[str, ...]
    tasks: np.ndarray
    timeouts: tuple[int, ...]
    rounds: int
    fps: int = 30


@dataclass(frozen=True)
class Finished:
    result: RolloutResult


Event = RoundStarted | DenoiseStepEvent | RoundDone | TaskSwitched | Finished


# --------------------------------------------------------------------------- rollout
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
        floor_z: floor height for the foot-contact guidance.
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

    def __post_init__(self) -> None:
        if not self.plan:
            raise ValueRangeError("nothing to roll out: the plan has no tasks")
        if self.config.history >= self.config.round_frames:
            raise ValueRangeError("history must be shorter than a round")
        p = np.asarray(self.start_params, np.float64).reshape(-1)
        if p.shape != (69,) or not np.isfinite(p).all():
            raise ValueRangeError("start pose must be 69 finite numbers (orient 3, body pose 63, translation 3)")
        self._gen = torch.Generator().manual_seed(int(self.config.seed))

    # ------------------------------------------------------------------ public
    def __iter__(self) -> Iterator[Event]:
        return self.events()

    def run(self) -> RolloutResult:
        """Run to the end without looking at the events."""
        for ev in self.events():
            if isinstance(ev, Finished):
                return ev.result
        raise RuntimeError("rollout ended without a result")  # pragma: no cover

    def events(self) -> Iterator[Event]:
        cfg = self.config
        b = cfg.num_samples
        motion = np.repeat(np.asarray(self.start_params, np.float64)[None, None], b, 0).repeat(cfg.history, 1)  # (B, H, 69)
        actions: list[str] = [self.plan[0].action] * cfg.history
        tasks: list[int] = [0] * cfg.history
        timeouts: list[int] = []
        rnd = 0
        for ti, task in enumerate(self.plan):
            cap = math.ceil(task.frames / (cfg.round_frames - cfg.history)) + cfg.extra_rounds
            done = False
            for k in range(cap):
                rounds_left = cap - k
                new, started, steps = self._round(rnd, ti, task, motion, rounds_left)
                yield started
                yield from steps
                x = new.pop().astype(np.float64)  # the final (B, S, 69) world motion of the round
                motion = self._blend(motion, x)
                actions += [task.action] * (cfg.round_frames - cfg.history)
                tasks += [ti] * (cfg.round_frames - cfg.history)
                yield RoundDone(rnd, ti, motion.astype(np.float32))
                rnd += 1
                if self._reached(task, motion):
                    done = True
                    break
            if not done:
                timeouts.append(ti)
            nxt = ti + 1 if ti + 1 < len(self.plan) else None
            yield TaskSwitched(ti, nxt, "reached" if done else "timeout")
        result = RolloutResult(motion.astype(np.float32), tuple(actions), np.asarray(tasks), tuple(timeouts), rnd)
        yield Finished(result)

    # ------------------------------------------------------------------ one round
    def _round(self, rnd: int, ti: int, task: PlannedTask, motion: np.ndarray, rounds_left: int):
        """Prepare and (lazily) sample one round. Returns ``(holder, started, steps)``: the
        steps generator fills ``holder`` with the world motion when it finishes."""
        h = self.config.history
        b = motion.shape[0]
        history = motion[:, -h:]  # (B, H, 69) world
        anchors, hist_c, hist_j, to_can = [], [], [], []
        for i in range(b):
            clip = Motion(history[i].astype(np.float32))
            joints = clip.joints(self.body).astype(np.float64)  # (H, 22, 3)
            r, t = body_frame(joints[0])
            to_can.append((r, t))
            anchors.append(BodyFrame.from_joints(joints[0]))
            hist_c.append(clip.transformed(r, t, self.body).params)
            hist_j.append(joints @ r.T + t)  # the same rigid move as the params: (H, 22, 3) canonical
        maps = [triplane_fast(self.occ, f) for f in anchors]
        batch = self._batch(task, anchors, to_can, hist_c, hist_j, maps, rounds_left, motion)
        started = RoundStarted(rnd, ti, task.action, anchors[0], maps[0])
        holder: list[np.ndarray] = []
        return holder, started, self._steps(rnd, batch, to_can, holder)

    def _batch(self, task, anchors, to_can, hist_c, hist_j, maps, rounds_left, motion) -> dict:
        cfg = self.config
        s, h = cfg.round_frames, cfg.history
        b = len(anchors)
        action = ACTIONS.index(task.action)
        known = np.zeros((b, s, 69), np.float32)
        known_mask = np.zeros((b, s), bool)
        hint = np.zeros((b, s, 22, 3), np.float32)
        hint_mask = np.zeros((b, s, 22), bool)
        dir_hint = np.zeros((b, HINT_DIM), np.float32)
        for i in range(b):
            r, t = to_can[i]
            known[i, :h] = hist_c[i]
            known_mask[i, :h] = True
            hist_joints = hist_j[i]  # (H, 22, 3) canonical
            hint[i, :h] = hist_joints
            hint_mask[i, :h] = True
            goal_c = self._goal_joints(task, r, t, hist_joints[0])  # (22, 3) canonical
            d = goal_c - hist_joints[0]
            dir_hint[i] = clip_norm(d, cfg.hint_clip).reshape(-1)
            pelvis_xy = (motion[i, -1, 66:68])  # rough current position (translation)
            if task.action in ("sit", "lie") and task.goal_params is not None:
                dist = np.linalg.norm(task.goal_params[66:68] - pelvis_xy)
                if dist < cfg.target_reach or rounds_left <= 1:
                    tgt = Motion(task.goal_params[None].astype(np.float32)).transformed(r, t, self.body)
                    known[i, s - 1] = tgt.params[0]
                    known_mask[i, s - 1] = True
                    hint[i, s - 1] = tgt.joints(self.body)[0]
                    hint_mask[i, s - 1] = True
            elif task.action == "walk":
                hint[i, s - 1, 0] = self._walk_carrot(task, r, t, hist_joints[0])
                hint_mask[i, s - 1, 0] = True
        batch = {
            "action": torch.full((b,), action, dtype=torch.int64),
            "joint_hint": torch.as_tensor(hint),
            "joint_hint_mask": torch.as_tensor(hint_mask),
            "dir_hint": torch.as_tensor(dir_hint),
            "scene_valid": torch.ones(b),
            "_known": torch.as_tensor(known),
            "_known_mask": torch.as_tensor(known_mask),
        }
        for p in MODEL_PLANES:
            batch[f"{p}_depth"] = torch.as_tensor(np.stack([m[p].depth for m in maps]))
            batch[f"{p}_rgb"] = torch.as_tensor(np.stack([m[p].rgb for m in maps]))
            labels = np.stack([m[p].label for m in maps]).astype(np.int64)
            batch[f"{p}_label"] = torch.as_tensor(labels if cfg.semantics else np.zeros_like(labels))
        return batch

    def _goal_joints(self, task: PlannedTask, r: np.ndarray, t: np.ndarray, current: np.ndarray) -> np.ndarray:
        """``(22, 3)`` the task's goal in the canonical frame: the target pose's joints for a
        sit / lie / stand-up with a known end pose, else the pelvis goal (xy at the current
        height) repeated for every joint (official: pelvis only for walking)."""
        if task.goal_params is not None and task.action != "walk":
            g = Motion(task.goal_params[None].astype(np.float32)).transformed(r, t, self.body).joints(self.body)[0]
            return g.astype(np.float64)
        goal = np.array([task.goal_xy[0], task.goal_xy[1], 0.0]) @ r.T + t
        goal[2] = current[0, 2]
        return np.repeat((goal - current[0])[None], 22, 0) + current[0]

    def _walk_carrot(self, task: PlannedTask, r, t, current: np.ndarray) -> np.ndarray:
        """Pelvis target one round ahead along the planned path (canonical frame)."""
        cfg = self.config
        speed = task.path.length / max(task.duration, 1e-6) if task.path is not None else 1.0
        ahead = speed * (cfg.round_frames - 1) / 30.0
        cur_world = (current[0] - t) @ r  # canonical -> world
        point = _point_along(task.path.waypoints if task.path is not None else np.array([task.goal_xy]), cur_world[:2], ahead)
        w = np.array([point[0], point[1], 0.0]) @ r.T + t
        w[2] = current[0, 2]
        return w

    def _steps(self, rnd: int, batch: dict, to_can, holder: list) -> Iterator[DenoiseStepEvent]:
        cfg = self.config
        known, known_mask = batch.pop("_known"), batch.pop("_known_mask")
        with torch.no_grad():
            cond = self.model.encode_conditions(batch)
        guidance = self._guidance(batch, to_can) if cfg.guidance else None
        sampler = SamplerConfig(steps=cfg.steps)
        steps = self.diffusion.denoise(self.model, cond, sampler, known=known, known_mask=known_mask,
                                       guidance=guidance, generator=self._gen, use_control=cfg.use_control)
        to_world = functools.partial(self._to_world, to_can=to_can)
        last = None
        while True:
            with torch.no_grad():  # per step, so the consumer never runs with grad mode changed
                st = next(steps, None)
            if st is None:
                break
            last = st
            yield DenoiseStepEvent(rnd, st.index, cfg.steps, st.t, st.x_t, st.x0,
                                   None if st.guidance_loss is None else st.guidance_loss.numpy(), to_world)
        holder.append(self._to_world(last.x_prev, to_can))

    def _guidance(self, batch: dict, to_can):
        from ssomotion.model.guidance import GuidanceTargets, SceneGuidance, body_points

        b = batch["action"].shape[0]
        rs = torch.tensor(np.stack([r.T for r, _ in to_can]), dtype=torch.float32)  # canonical -> world rotation
        ts = torch.tensor(np.stack([-(r.T @ t) for r, t in to_can]), dtype=torch.float32)
        targets = GuidanceTargets(
            action=batch["action"],
            hint=batch["joint_hint"], hint_mask=batch["joint_hint_mask"],
            xy_hint=torch.zeros_like(batch["joint_hint"]), xy_hint_mask=torch.zeros_like(batch["joint_hint_mask"]),
            sdf=self.sdf, to_world=(rs, ts), floor_z=torch.full((b,), float(self.floor_z)),
        )
        cfg = self.guidance_config
        if cfg.via != self.config.guidance_via:
            cfg = dataclasses.replace(cfg, via=self.config.guidance_via)
        return SceneGuidance(cfg, body_points(self.body), targets)

    def _to_world(self, x: torch.Tensor, to_can) -> np.ndarray:
        """``(B, S, 69)`` canonical motion -> world (each sample by its own anchor)."""
        x = x.detach().cpu().numpy()
        out = np.empty_like(x)
        for i, (r, t) in enumerate(to_can):
            out[i] = Motion(x[i]).transformed(r.T, -(r.T @ t), self.body).params
        return out

    # ------------------------------------------------------------------ helpers
    def _blend(self, motion: np.ndarray, new: np.ndarray) -> np.ndarray:
        """Blend ``new (B, S, 69)`` into ``motion (B, T, 69)`` over the H overlap frames."""
        h = self.config.history
        w = self.config.blend_weights  # (H,)
        old = motion[:, -h:]
        nw = new[:, :h]
        rot = slerp_axis_angle(torch.as_tensor(old[..., :66].reshape(*old.shape[:2], 22, 3)),
                               torch.as_tensor(nw[..., :66].reshape(*nw.shape[:2], 22, 3)),
                               torch.as_tensor(np.broadcast_to(w[None, :, None], (old.shape[0], h, 22)).copy())).numpy()
        trans = (1 - w)[None, :, None] * old[..., 66:] + w[None, :, None] * nw[..., 66:]
        blended = np.concatenate([rot.reshape(*old.shape[:2], 66), trans], -1)
        return np.concatenate([motion[:, :-h], blended, new[:, h:]], axis=1)

    def _reached(self, task: PlannedTask, motion: np.ndarray) -> bool:
        """Has sample 0 done ``task`` at its last frame?"""
        last = Motion(motion[0, -1:].astype(np.float32)).joints(self.body)[0]
        if task.action == "walk":
            return bool(np.linalg.norm(last[0, :2] - task.goal_xy) <= self.config.walk_tolerance)
        if task.goal_params is not None:
            goal = Motion(task.goal_params[None].astype(np.float32)).joints(self.body)[0]
            return bool(np.linalg.norm(last[0] - goal[0]) <= self.config.pose_tolerance)
        return True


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
