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
  task's target pose: squared joint offsets, which also set the facing (hips);
- **prior**: squared displacement, so what is fine stays as synthesised.

Every term is a mean over the window's frames. The result is kept only where it lowers the
loss (the input otherwise).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import torch
from torch import Tensor

from ssomotion.body.skeleton import LEFT_HIP, NECK, PELVIS, RIGHT_HIP
from ssomotion.errors import ValueRangeError
from ssomotion.synthesis.footlock import runs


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
        penetration_tol: furniture depth below which a point costs nothing, m (the SDF is a
            4 cm voxel field).
        max_speed: pelvis speed above which the speed hinge acts, m/s (a person sits down at
            under 1.5 m/s; the gates allow 3).
        w_penetration, w_floor: per m^2 of depth, summed over points.
        w_acc: per (m/frame^2)^2 of joint acceleration, summed over joints.
        w_speed: per (m/frame)^2 of pelvis speed above ``max_speed``.
        w_target: per m^2 of joint offset from the target, summed over joints.
        max_lean_deg, w_lean: the trunk (pelvis -> neck) may lean back this far from the
            vertical before the lean term acts, per rad^2 beyond it (a body that sits down
            leaning back falls; the training sits lean back at most 5.9 degrees).
        w_prior, w_residual: per unit^2 of the smooth displacement / the per-frame residual,
            summed over the 69 numbers.
        fps: frames per second of the motion.
    """

    actions: tuple[str, ...] = ("sit", "lie")
    context: int = 10
    iterations: int = 150
    lr: float = 0.01
    knot_frames: float = 8.0
    surface_points: int = 192
    penetration_tol: float = 0.01
    max_speed: float = 2.0
    w_penetration: float = 100.0
    w_floor: float = 300.0
    w_acc: float = 1e4
    w_speed: float = 1e4
    w_target: float = 30.0
    max_lean_deg: float = 10.0
    w_lean: float = 200.0
    w_prior: float = 0.01
    w_residual: float = 1.0
    fps: float = 30.0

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
        self.skinner = point_skinner(body, torch.cat([pts.surface_ids, pts.foot_ids]))
        if self.skinner is None:
            raise ValueRangeError("the interaction refinement needs a BodyModel (forward kinematics with skinned points)")

    def refine(self, params: np.ndarray, runs_: Sequence[Run]) -> np.ndarray:
        """``(T, 69)`` ``params`` with each run refined in turn (frames outside the runs
        come back exactly as given)."""
        p = np.asarray(params, np.float32).copy()
        if p.ndim != 2 or p.shape[1] != 69:
            raise ValueRangeError(f"refinement needs a (T, 69) motion, got {p.shape}")
        for run in runs_:
            if run.end - run.start < 2 or self.config.iterations == 0:
                continue
            a = max(run.start - self.config.context, 0)
            b = min(run.end + self.config.context, len(p))
            p[a:b] = self._fit(p[a:b], run.start - a, run.end - a, run)
        return p

    def loss_terms(self, q: Tensor, free: Tensor, goal_joints: Tensor | None, hold: int,
                   upright: bool = True) -> dict[str, Tensor]:
        """The weighted terms of window ``q (N, 69)``: ``free (N,) bool`` the frames that may
        move (the target acts on the last ``hold`` of them); ``upright``: with the lean term
        (a sit, not a lie-down)."""
        cfg = self.config
        joints, pts = self.skinner(q)  # (N, 22, 3), (N, P, 3)
        out = {}
        if self.sdf is not None:
            depth = torch.relu(-self.sdf.query(pts) - cfg.penetration_tol)
            out["penetration"] = cfg.w_penetration * depth.pow(2).sum(-1).mean()
        out["floor"] = cfg.w_floor * torch.relu(self.floor_z - pts[..., 2]).pow(2).sum(-1).mean()
        if len(q) >= 3:
            acc = joints[2:] - 2 * joints[1:-1] + joints[:-2]
            out["acc"] = cfg.w_acc * acc.pow(2).sum((-1, -2)).mean()
        speed = (joints[1:, 0] - joints[:-1, 0]).norm(dim=-1)
        out["speed"] = cfg.w_speed * torch.relu(speed - cfg.max_speed / cfg.fps).pow(2).mean()
        if upright and cfg.w_lean > 0:
            trunk = joints[:, NECK] - joints[:, PELVIS]
            across = joints[:, LEFT_HIP, :2] - joints[:, RIGHT_HIP, :2]
            ahead = (trunk[:, 0] * across[:, 1] - trunk[:, 1] * across[:, 0]) / across.norm(dim=-1).clamp_min(1e-6)
            back = torch.atan2(-ahead, trunk[:, 2])  # rad the trunk leans back (whole_motion.lean_back)
            out["lean"] = cfg.w_lean * torch.relu(back - math.radians(cfg.max_lean_deg)).pow(2).mean()
        if goal_joints is not None:
            idx = torch.nonzero(free).reshape(-1)[-hold:]
            out["target"] = cfg.w_target * (joints[idx] - goal_joints).pow(2).sum((-1, -2)).mean()
        return out

    def _fit(self, window: np.ndarray, lo: int, hi: int, run: Run) -> np.ndarray:
        from ssomotion.model.guidance import temporal_basis

        cfg = self.config
        n = len(window)
        x = torch.as_tensor(window)
        basis = temporal_basis(n, lo, cfg.knot_frames, free_to=hi if hi < n else None)  # (N, K)
        free = torch.zeros(n, dtype=torch.bool)
        free[lo:hi] = True
        gate = free.to(x.dtype)[:, None]
        goal_joints = None
        if run.goal is not None:
            with torch.no_grad():
                goal_joints = self.body.joints(torch.as_tensor(run.goal)[None])[0]
        coef = torch.zeros(basis.shape[1], 69, requires_grad=True)
        resid = torch.zeros(n, 69, requires_grad=True)
        opt = torch.optim.Adam([coef, resid], lr=cfg.lr)
        hold = min(run.hold, hi - lo)

        def total(q: Tensor, smooth: Tensor, r: Tensor) -> Tensor:
            terms = self.loss_terms(q, free, goal_joints, hold, upright=run.action != "lie")
            prior = cfg.w_prior * smooth.pow(2).sum(-1).mean() + cfg.w_residual * r.pow(2).sum(-1).mean()
            return sum(terms.values()) + prior

        with torch.no_grad():
            start_loss = float(total(x, torch.zeros_like(x), torch.zeros_like(x)))
        for _ in range(cfg.iterations):
            with torch.enable_grad():
                smooth = (basis @ coef) * gate  # the gate makes the fixed frames exact (the basis is ~1e-17 there)
                r = resid * gate
                loss = total(x + smooth + r, smooth, r)
                opt.zero_grad(set_to_none=True)
                loss.backward()
            opt.step()
        with torch.no_grad():
            smooth, r = (basis @ coef) * gate, resid * gate
            q = x + smooth + r
            end_loss = float(total(q, smooth, r))
        return q.numpy() if end_loss < start_loss else window


def refine_interactions(body, params: np.ndarray, actions: Sequence[str], tasks: Sequence[int], plan, sdf,
                        floor_z: float, config: RefineConfig = RefineConfig()) -> np.ndarray:
    """``(T, 69)`` ``params`` with its interaction runs refined (see the module docstring):
    ``actions (T,)`` / ``tasks (T,)`` per frame, ``plan`` the planned tasks (their targets
    and holds), ``sdf`` the furniture SDF (None: no penetration term), ``floor_z`` metres."""
    found = interaction_runs(actions, tasks, plan, config)
    if not found:
        return np.asarray(params, np.float32).copy()
    return InteractionRefiner(body, sdf, floor_z, config).refine(params, found)
