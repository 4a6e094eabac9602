"""Whole-motion refinement of the interaction frames after a rollout (*ours*; not in the
paper or its code).

The shipped model does not sit on its own (issue 14): its sit and lie frames come out of
the guidance with single frames under the floor, legs in the seat front and pelvis jumps
between frames, and the sit may end turned away from the seat's front. Like the foot lock
(:mod:`ssomotion.synthesis.footlock`), this pass fits body parameters by Adam through
forward kinematics (joints and a few hundred surface points from one 22-joint pass,
:class:`~ssomotion.body.model.PointSkinner`; no full-mesh skinning), here for each run of
``RefineConfig.actions`` frames (one task's sit or lie) in one go:

- **what moves**: all 69 numbers of the run's frames, as one smooth displacement over time
  (cubic B-spline bumps every ``knot_frames`` frames,
  :func:`~ssomotion.model.guidance.temporal_basis`) plus a small per-frame residual (which
  is what can take out a spike the smooth part cannot); the ``context`` frames before the
  run (and after it, when a task follows) stay fixed and only take part in the smoothness
  terms, so the run leaves the walk without a jump and the walk frames are never moved;
- **penetration**: ``sum_points ReLU(depth - penetration_tol)^2`` per frame in the
  furniture SDF (:func:`~ssomotion.synthesis.solid.furniture_sdf`: the guidance's voxel
  SDF without the floor classes);
- **floor**: the floor is a half-space: ``sum_points ReLU(floor_z - z)^2`` per frame;
- **smoothness**: squared joint acceleration (m/frame^2) and a hinge on the pelvis speed
  above ``max_speed``;
- **lean** (sits only): a hinge on how far the trunk (pelvis -> neck) leans back from the
  vertical, beyond ``max_lean_deg`` (a body sitting down leans forward; the rollouts fell back onto
  the seat 38 degrees back);
- **target**: the last ``hold`` frames of the run (the task's hold, at least one) on the
  task's target pose: squared joint offsets;
- **facing**: the squared difference of the hips' horizontal facing
  (:func:`~ssomotion.body.posture.facing`, a unit vector) from the target's over the hold
  (``w_facing``), and over the whole run (``w_turn``) from a path that turns at a steady
  rate, the short way, from the facing the run starts with (its last context frame) to the
  target's, reached when the hold begins. The shipped model turns its sits about 50 degrees
  counter-clockwise whatever the seat (demo sofa, seed 0: from the approach heading -140 to
  -88 while the target faces 180), and the joint offsets alone then whip the body round in
  the last frames (90 degrees in half a second) or leave it 10 degrees off: 10 degrees of
  hips move each hip 2 cm;
- **planted feet** (sits only): a foot that stands flat in two consecutive frames (its
  ankle and toe base within ``plant_flat`` of their lowest over the run, as the gate reads
  it, or of a standing body's heights; read from each iteration's motion, without a
  gradient) does not move between them:
  the horizontal path of its ankle and toe-base joints, a smoothed absolute value, so the
  term costs the distance a foot glides (the gate's ``foot_slide``) and not its square,
  which a glide spread thinly over many frames would make cheap;
- **prior**: squared displacement, so what is fine stays as synthesised.

Every term is a mean over the window's frames. The result is kept only where it lowers the
loss (the input otherwise).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import torch
from torch import Tensor

from ssomotion.body.posture import facing, lean_back
from ssomotion.conventions import FPS, MOTION_DIM
from ssomotion.data.checks import FOOT_SIDES
from ssomotion.errors import ValueRangeError
from ssomotion.model.sdf import NearSurface
from ssomotion.synthesis.footlock import runs, standing_feet

#: m; the refinement samples the furniture SDF only at points nearer than this to it
#: (:class:`~ssomotion.model.sdf.NearSurface`: the same depths, a seventh of the samples
#: in the flagship sit's window).
SDF_MARGIN = 0.2


@dataclass(frozen=True)
class RefineConfig:
    """Interaction refinement settings (ours).

    Attributes:
        actions: the runs of these actions' frames are refined (the others never move).
        context: fixed frames each side of a run inside the smoothness terms.
        iterations, lr: Adam iterations and learning rate (rad or m per step).
        knot_frames: spacing of the smooth displacement's B-spline knots, frames.
        surface_points: body surface points (farthest-point sampled) in the penetration and
            floor terms, besides the toes and heels.
        leg_points: with > 0, also the leg points among this many farthest-point samples
            (:func:`~ssomotion.synthesis.footlock.leg_point_ids`) in the penetration and
            floor terms: a denser sampling of the shins and ankles, which went 5-11 cm into
            seat fronts and under the floor between the sparser surface points.
        penetration_tol: furniture depth below which a point costs nothing, m (the SDF is a
            4 cm voxel field).
        max_speed: pelvis speed above which the speed hinge acts, m/s (a person sits down at
            under 1.5 m/s; the gates allow 3).
        w_penetration, w_floor: per m^2 of depth, summed over points. ``w_floor`` 300 left a
            sit's ankle 5.4 cm under the floor in its landing (7 gate rooms, 34 sit samples,
            with the leg points); 1000 left at most 3.8 cm, the furniture depth, lean and
            acceleration as they were. ``w_penetration`` 100 left a lie-down's knees 0.22 m in
            the demo room's bed for 6 frames as it lay back; 1000 left 0.125 there, and on 7
            gate rooms the worst sit / lie furniture depth went 0.073 / 0.060 -> 0.064 / 0.044
            (the floor 0.038 -> 0.044, under the gates' 0.05).
        w_acc: per (m/frame^2)^2 of joint acceleration, summed over joints.
        w_speed: per (m/frame)^2 of pelvis speed above ``max_speed``.
        w_target: per m^2 of joint offset from the target, summed over joints.
        w_facing: per unit^2 of the facing's (unit vector) difference from the target's, on
            the hold frames.
        w_turn: the same from the facing path, on all free frames of a run with a target.
            With 3000 (300 left the demo sofa sit of seed 0 turning 30 degrees the wrong way
            before the end) and ``lr`` 0.02 (0.01 left bumps of 5 degrees back in the turn)
            the body turns onto the seat at a steady rate; on 8 gate rooms (38 sits, 12
            lie-downs) the worst furniture and floor depths and accelerations did not rise
            (sit 0.064 / 0.031 m, lie 0.078 / 0.023 m, all under 12 m/s^2) and the worst
            backward lean fell from 10.7 to 7.3 degrees.
        max_lean_deg, w_lean: the trunk (pelvis -> neck) may lean back this far from the
            vertical before the lean term acts, per rad^2 beyond it (a body that sits down
            leaning back falls; the training sits lean back at most 5.9 degrees). 10 and 200
            left a fall of up to 34 degrees in the frames where the body lands on the seat
            (12 of 30 gate sit samples in five rooms over the gate's 20); 5 and 2000 left at
            most 18, the furniture depth and the facing as they were.
        w_plant, plant_flat, plant_eps: per m of a flat foot's glide (its ankle and toe-base
            joints, ``sqrt(d^2 + eps^2) - eps`` per frame pair) in sits, a foot being flat
            while both joints are within ``plant_flat`` of their lowest over the run (the
            gate's reading) or of a standing body's heights (:func:`standing_feet`; a
            synthesised sit's feet can dip under the floor, which makes that frame the
            lowest). 300:
            flagship seeds 0-9 glide at most 0.060 m (0.41-0.67 before, seeds 0-4, from the
            old 0.8-1.0 m approach); 1000 and 3000 left more on seeds 0 and 9 (0.14-0.21),
            Adam's steps being per number. The mask read once from the synthesised sit
            instead of each iteration missed the feet the floor term brings down (seed 3:
            0.20 m left), and the standing heights alone missed a foot skimming in with its
            heel 2.5 cm up (demo-room front sit, seeds 0 / 3 / 5: 0.20 / 0.14 / 0.11 m, with
            both readings 0.09 / 0.12 / 0.07).
        w_prior, w_residual: per unit^2 of the smooth displacement / the per-frame residual,
            summed over the 69 numbers.
        fps: frames per second of the motion.
    """

    actions: tuple[str, ...] = ("sit", "lie")
    context: int = 10
    iterations: int = 150
    lr: float = 0.02
    knot_frames: float = 8.0
    surface_points: int = 192
    leg_points: int = 768
    penetration_tol: float = 0.01
    max_speed: float = 2.0
    w_penetration: float = 1000.0
    w_floor: float = 1000.0
    w_acc: float = 1e4
    w_speed: float = 1e4
    w_target: float = 30.0
    w_facing: float = 300.0
    w_turn: float = 3000.0
    max_lean_deg: float = 5.0
    w_lean: float = 2000.0
    w_plant: float = 300.0
    plant_flat: float = 0.02
    plant_eps: float = 0.002
    w_prior: float = 0.01
    w_residual: float = 1.0
    fps: float = float(FPS)

    def __post_init__(self) -> None:
        if self.iterations < 0 or self.lr <= 0 or self.knot_frames <= 0 or self.context < 0 or self.surface_points < 0:
            raise ValueRangeError(f"refinement needs iterations >= 0, lr > 0, knot_frames > 0, context >= 0 and "
                                  f"surface_points >= 0, got {self.iterations}, {self.lr}, {self.knot_frames}, "
                                  f"{self.context}, {self.surface_points}")


@dataclass(frozen=True)
class Run:
    """One stretch of frames to refine: ``[start, end)`` of the motion, the target pose
    ``goal (69,)`` it ends in (None: no target term) and the frames it holds it."""

    start: int
    end: int
    goal: np.ndarray | None
    hold: int = 1
    action: str = "sit"


def interaction_runs(actions: Sequence[str], tasks: Sequence[int], plan, config: RefineConfig = RefineConfig()) -> list[Run]:
    """The :class:`Run` of each task in ``plan`` whose frames (``tasks (T,)`` task index per
    frame, ``actions (T,)`` names) have an action in ``config.actions``."""
    acts = np.asarray(actions)
    out = []
    for s, e, k in runs(np.asarray(tasks, np.int64)):
        if str(acts[s]) not in config.actions:
            continue
        task = plan[k]
        goal = None if task.goal_params is None else np.asarray(task.goal_params, np.float32)
        out.append(Run(s, e, goal, max(1, int(task.hold_frames)), str(acts[s])))
    return out


class InteractionRefiner:
    """Refines interaction runs of motions of one body in one scene (see the module).

    Several motions are refined in one batch (:meth:`refine_many`): their windows are
    stacked along the frame axis and go through one forward-kinematics pass per iteration,
    and every term is a per-window mean, so each window's gradient -- and with Adam's
    per-number steps, its result -- is the one it gets when refined alone.

    Args:
        body: a :class:`~ssomotion.body.model.BodyModel`.
        sdf: the furniture's :class:`~ssomotion.model.sdf.SceneSDF` (world frame), or None
            (no penetration term).
        floor_z: the floor height, m.
    """

    def __init__(self, body, sdf, floor_z: float, config: RefineConfig = RefineConfig()):
        from ssomotion.model.guidance import body_points, point_skinner

        self.body, self.sdf, self.floor_z, self.config = body, sdf, float(floor_z), config
        pts = body_points(body, config.surface_points)
        ids = torch.cat([pts.surface_ids, pts.foot_ids])
        if config.leg_points > 0 and hasattr(body, "smplx"):
            from ssomotion.synthesis.footlock import leg_point_ids

            legs = leg_point_ids(body, config.leg_points)
            ids = torch.cat([ids, legs[~torch.isin(legs, ids)]])
        self.skinner = point_skinner(body, ids)
        self.rest_feet = standing_feet(body)
        if self.skinner is None:
            raise ValueRangeError("the interaction refinement needs a BodyModel (forward kinematics with skinned points)")

    def refine(self, params: np.ndarray, runs_: Sequence[Run]) -> np.ndarray:
        """``(T, 69)`` ``params`` with each run refined in turn (frames outside the runs
        come back exactly as given)."""
        return self.refine_many([params], [runs_])[0]

    def refine_many(self, motions: Sequence[np.ndarray], runs_per: Sequence[Sequence[Run]]) -> list[np.ndarray]:
        """Each ``motions[i] (T_i, 69)`` with its runs ``runs_per[i]`` refined in turn, the
        k-th runs of all motions in one batch."""
        out = []
        for p in motions:
            p = np.asarray(p, np.float32).copy()
            if p.ndim != 2 or p.shape[1] != MOTION_DIM:
                raise ValueRangeError(f"refinement needs a (T, 69) motion, got {p.shape}")
            out.append(p)
        if self.config.iterations == 0:
            return out
        todo = [[r for r in rs if r.end - r.start >= 2] for rs in runs_per]
        for k in range(max((len(rs) for rs in todo), default=0)):
            wave = [(i, rs[k]) for i, rs in enumerate(todo) if k < len(rs)]
            spans = [(max(r.start - self.config.context, 0), min(r.end + self.config.context, len(out[i]))) for i, r in wave]
            fitted = self._fit([_Window(out[i][a:b], r.start - a, r.end - a, r) for (i, r), (a, b) in zip(wave, spans)])
            for (i, _), (a, b), q in zip(wave, spans, fitted):
                out[i][a:b] = q
        return out

    def _fit(self, windows: Sequence["_Window"]) -> list[np.ndarray]:
        """The windows fitted together (each kept as given unless its loss went down)."""
        from ssomotion.model.guidance import temporal_basis

        cfg = self.config
        lay = _Layout.of(windows, self.body)
        x = torch.as_tensor(np.concatenate([w.params for w in windows]))
        basis = torch.block_diag(*[temporal_basis(len(w.params), w.lo, cfg.knot_frames,
                                                  free_to=w.hi if w.hi < len(w.params) else None) for w in windows])
        gate = lay.free.to(x.dtype)[:, None]
        coef = torch.zeros(basis.shape[1], MOTION_DIM, requires_grad=True)
        resid = torch.zeros(len(x), MOTION_DIM, requires_grad=True)
        opt = torch.optim.Adam([coef, resid], lr=cfg.lr)
        near = None if self.sdf is None else NearSurface(self.sdf, cfg.penetration_tol, SDF_MARGIN)
        with torch.no_grad():
            start_loss = self.window_losses(x, torch.zeros_like(x), torch.zeros_like(x), lay, near)
        for _ in range(cfg.iterations):
            with torch.enable_grad():
                smooth = (basis @ coef) * gate  # the gate makes the fixed frames exact (the basis is ~1e-17 there)
                r = resid * gate
                loss = self.window_losses(x + smooth + r, smooth, r, lay, near).sum()
                opt.zero_grad(set_to_none=True)
                loss.backward()
            opt.step()
        with torch.no_grad():
            smooth, r = (basis @ coef) * gate, resid * gate
            q = x + smooth + r
            better = (self.window_losses(q, smooth, r, lay, near) < start_loss).tolist()
        q = q.numpy()
        return [q[a:b] if ok else w.params for w, (a, b), ok in zip(windows, lay.spans, better)]

    def window_losses(self, q: Tensor, smooth: Tensor, resid: Tensor, lay: "_Layout",
                      near: NearSurface | None = None) -> Tensor:
        """``(W,)`` the loss of each window of the stacked ``q (N, 69)`` (its smooth and
        per-frame displacements ``smooth``, ``resid`` for the prior): the terms of
        :meth:`frame_terms` and the prior, each a mean over the window's frames."""
        cfg = self.config
        terms = self.frame_terms(q, lay, near)
        prior = cfg.w_prior * smooth.pow(2).sum(-1) + cfg.w_residual * resid.pow(2).sum(-1)
        terms["prior"] = (prior, lay.per_frame)
        total = q.new_zeros(len(lay.spans))
        for value, weight in terms.values():
            total = total.index_add(0, lay.window[: len(value)], value * weight)
        return total

    def frame_terms(self, q: Tensor, lay: "_Layout", near: NearSurface | None = None) -> dict[str, tuple[Tensor, Tensor]]:
        """``{name: (value, weight)}``: per frame (or frame triple / pair, rows starting at a
        frame) of the stacked windows ``q (N, 69)``, the weighted term's value and the
        weight that makes its sum over a window that window's mean (0 where a row is not
        counted: a difference across two windows, a lie-down's lean). ``near``: the
        furniture depth of a fit's iterations (:class:`~ssomotion.model.sdf.NearSurface`,
        which samples only near the surfaces; None: a new one, for one call)."""
        cfg = self.config
        joints, pts = self.skinner(q)  # (N, 22, 3), (N, P, 3)
        out = {}
        if self.sdf is not None:
            depth = (near or NearSurface(self.sdf, cfg.penetration_tol, SDF_MARGIN)).depth(pts)
            out["penetration"] = (cfg.w_penetration * depth.pow(2).sum(-1), lay.per_frame)
        out["floor"] = (cfg.w_floor * torch.relu(self.floor_z - pts[..., 2]).pow(2).sum(-1), lay.per_frame)
        acc = joints[2:] - 2 * joints[1:-1] + joints[:-2]
        out["acc"] = (cfg.w_acc * acc.pow(2).sum((-1, -2)), lay.per_triple)
        speed = (joints[1:, 0] - joints[:-1, 0]).norm(dim=-1)
        out["speed"] = (cfg.w_speed * torch.relu(speed - cfg.max_speed / cfg.fps).pow(2), lay.per_pair)
        if cfg.w_lean > 0:
            back = lean_back(joints)  # rad the trunk leans back, as the gates read it
            out["lean"] = (cfg.w_lean * torch.relu(back - math.radians(cfg.max_lean_deg)).pow(2), lay.per_upright)
        out["target"] = (cfg.w_target * (joints - lay.goal_joints).pow(2).sum((-1, -2)), lay.per_target)
        ahead = facing(joints)
        if cfg.w_facing > 0:
            out["facing"] = (cfg.w_facing * (ahead - facing(lay.goal_joints)).pow(2).sum(-1), lay.per_target)
        if cfg.w_turn > 0:
            out["turn"] = (cfg.w_turn * (ahead - lay.path_facing).pow(2).sum(-1), lay.per_turn)
        if cfg.w_plant > 0 and len(q) > 1:
            feet = joints[:, list(FOOT_SIDES)]  # (N, 2 sides, (ankle, toe), 3)
            with torch.no_grad():
                planted = self._planted(feet[..., 2], lay)
            step = (feet[1:] - feet[:-1])[..., :2]
            glide = (step.pow(2).sum(-1) + cfg.plant_eps ** 2).sqrt() - cfg.plant_eps  # (N-1, 2, 2)
            out["plant"] = (cfg.w_plant * (glide.sum(-1) * planted).sum(-1), lay.per_pair)
        return out

    def _planted(self, z: Tensor, lay: "_Layout") -> Tensor:
        """``(N-1, 2)`` 1 where a foot stands flat in both frames of a pair inside a sit's
        free frames, from the ankle and toe-base heights ``z (N, 2, 2)``: within
        ``plant_flat`` of their lowest over the run (the gate's reading) or of a standing
        body's heights (a run whose feet dip under the floor has its lowest there)."""
        cfg = self.config
        run = lay.plant_frames > 0
        idx = lay.window[:, None, None].expand_as(z)
        lowest = torch.full((len(lay.spans), 2, 2), math.inf, dtype=z.dtype).scatter_reduce(
            0, idx, torch.where(run[:, None, None], z, torch.full_like(z, math.inf)), "amin")[lay.window]
        rest = torch.as_tensor(self.rest_feet + self.floor_z, dtype=z.dtype)
        flat = ((z - lowest < cfg.plant_flat) | (z < rest + cfg.plant_flat)).all(-1) & run[:, None]
        return (flat[1:] & flat[:-1]).to(z.dtype)


@dataclass(frozen=True)
class _Window:
    """A run's frames with its fixed context: ``params (N, 69)``, free frames ``[lo, hi)``."""

    params: np.ndarray
    lo: int
    hi: int
    run: Run


@dataclass(frozen=True)
class _Layout:
    """Where the windows lie in their stack (N frames in all) and each row's weight in its
    window's means: ``window (N,)`` the window of each frame; ``free (N,) bool``;
    ``per_frame (N,)`` 1/n; ``per_pair (N-1,)`` / ``per_triple (N-2,)`` 1/(n-1) / 1/(n-2)
    for a difference inside one window, 0 across two; ``per_upright (N,)`` 1/n in sits
    (lean term), 0 in lie-downs; ``per_target (N,)`` 1/hold on the last ``hold`` free frames
    of a window with a target pose, whose joints are ``goal_joints (N, 22, 3)`` there;
    ``per_turn (N,)`` 1/(free frames) on the free frames of such a window, whose facing path
    (see the module docstring) is ``path_facing (N, 2)``; ``plant_frames (N,)`` 1 on a
    sit's free frames (the planted-feet term), 0 elsewhere."""

    spans: tuple[tuple[int, int], ...]
    window: Tensor
    free: Tensor
    per_frame: Tensor
    per_pair: Tensor
    per_triple: Tensor
    per_upright: Tensor
    per_target: Tensor
    goal_joints: Tensor
    per_turn: Tensor
    path_facing: Tensor
    plant_frames: Tensor

    @classmethod
    def of(cls, windows: Sequence[_Window], body) -> "_Layout":
        sizes = [len(w.params) for w in windows]
        n = sum(sizes)
        ends = np.cumsum(sizes)
        spans = tuple((int(e - s), int(e)) for s, e in zip(sizes, ends))
        window = np.repeat(np.arange(len(windows)), sizes)
        free = np.zeros(n, bool)
        per_frame = np.repeat([1.0 / s for s in sizes], sizes)
        upright = np.zeros(n)
        target = np.zeros(n)
        goal = np.zeros((n, 22, 3), np.float32)
        turn = np.zeros(n)
        path = np.zeros((n, 2), np.float32)
        plant = np.zeros(n, np.float32)
        for w, (a, b) in zip(windows, spans):
            free[a + w.lo:a + w.hi] = True
            if w.run.action != "lie":
                upright[a:b] = 1.0 / (b - a)
            if w.run.action == "sit":
                plant[a + w.lo:a + w.hi] = 1.0
            if w.run.goal is not None:
                hold = min(w.run.hold, w.hi - w.lo)
                with torch.no_grad():
                    goal[a + w.hi - hold:a + w.hi] = body.joints(torch.as_tensor(w.run.goal)[None])[0].numpy()
                target[a + w.hi - hold:a + w.hi] = 1.0 / hold
                with torch.no_grad():
                    ends = body.joints(torch.as_tensor(np.stack([w.params[max(w.lo - 1, 0)], w.run.goal]), dtype=torch.float32))
                path[a + w.lo:a + w.hi] = _turn_path(facing(ends).numpy(), w.hi - w.lo, hold)
                turn[a + w.lo:a + w.hi] = 1.0 / (w.hi - w.lo)

        def within(gap: int) -> np.ndarray:
            same = window[gap:] == window[:-gap]
            count = np.array([max(s - gap, 1) for s in sizes])[window[:-gap]]
            return np.where(same, 1.0 / count, 0.0)

        f = functools.partial(torch.tensor, dtype=torch.float32)
        return cls(spans, torch.as_tensor(window), torch.as_tensor(free), f(per_frame), f(within(1)), f(within(2)),
                   f(upright), f(target), torch.as_tensor(goal), f(turn), torch.as_tensor(path), f(plant))


def _turn_path(ends: np.ndarray, frames: int, hold: int) -> np.ndarray:
    """``(frames, 2)`` unit facings turning at a steady rate, the short way, from ``ends[0]``
    to ``ends[1]`` (``(2, 2)`` unit vectors), which is reached at frame ``frames - hold`` and
    held to the end."""
    a0, a1 = (math.atan2(float(e[1]), float(e[0])) for e in ends)
    turn = math.remainder(a1 - a0, 2 * math.pi)  # in [-pi, pi]: the short way round
    k = np.arange(1, frames + 1, dtype=np.float64)
    a = a0 + turn * np.clip(k / max(frames - hold, 1), 0.0, 1.0)
    return np.stack([np.cos(a), np.sin(a)], axis=-1).astype(np.float32)


def refine_interactions(body, params: np.ndarray, actions: Sequence[str], tasks: Sequence[int], plan, sdf,
                        floor_z: float, config: RefineConfig = RefineConfig()) -> np.ndarray:
    """``(T, 69)`` ``params`` with its interaction runs refined (see the module docstring):
    ``actions (T,)`` / ``tasks (T,)`` per frame, ``plan`` the planned tasks (their targets
    and holds), ``sdf`` the furniture SDF (None: no penetration term), ``floor_z`` metres."""
    return refine_all(body, [params], [actions], [tasks], [plan], sdf, floor_z, config)[0]


def refine_all(body, motions: Sequence[np.ndarray], actions: Sequence[Sequence[str]], tasks: Sequence[Sequence[int]],
               plans: Sequence, sdf, floor_z: float, config: RefineConfig = RefineConfig()) -> list[np.ndarray]:
    """:func:`refine_interactions` of several motions in one scene (per motion: its
    frames' actions and tasks and its plan), refined in one batch with the result of each
    alone (:class:`InteractionRefiner`)."""
    found = [interaction_runs(a, t, p, config) for a, t, p in zip(actions, tasks, plans)]
    if not any(found):
        return [np.asarray(m, np.float32).copy() for m in motions]
    return InteractionRefiner(body, sdf, floor_z, config).refine_many(motions, found)
