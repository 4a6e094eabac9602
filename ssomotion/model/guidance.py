"""Scene guidance during denoising (DIP, as in the official ``SceneDiffusion``).

At every reverse step with ``t >= min_t`` the posterior mean of each sample whose action is
in ``step_actions`` (ours: not walks, see :class:`GuidanceConfig`) takes one gradient step,
``mean -= scale * var * grad``, where ``var`` is the posterior variance floored at
``min_variance``, ``scale = scale_numerator / (most hinted frames of any joint)`` and
``grad`` the gradient of the guidance loss. The loss is evaluated on the body posed from
the model's x0 prediction from the mean at the next timestep (``via = "model"``, the
official DIP: one extra forward and backward pass of the denoiser per step), on this
step's x0 prediction (``via = "x0"``, the default: no extra model pass, the gradient of the
clean-motion loss is applied to the mean) or on the mean itself (``via = "x"``).

The loss is a weighted sum of pluggable terms (:data:`DEFAULT_TERMS`), each a function
``(BodyState, GuidanceTargets, GuidanceConfig) -> (B,)`` or None when its inputs are
missing; the weights depend on each sample's action (:class:`~ssomotion.model.config.GuidanceConfig`):

- ``hint``: per frame, the L2 norm of the hinted joints' offsets from their targets (all
  of a frame's hinted joints as one vector), summed over frames -- the OmniControl / DIP
  form that ``scale = scale_numerator / hinted frames`` normalises;
- ``xy_hint``: the same in the horizontal plane only (waypoints);
- ``smoothness``: ReLU(|joint acceleration| - 50 m/s^2);
- ``skating``: ReLU(min foot-joint speed - 0.5 m/s), joints 7, 8, 10, 11;
- ``penetration``: ReLU(-SDF - tol) at the body surface points, summed over the points (so a
  few points deep inside count as much as many points slightly inside), mean over frames;
- ``foot_contact``: ReLU(|lowest foot point z - floor| - 0.01 m).

The other terms are means over a sample's frames (and joints / points), then summed over the batch,
so each sample's gradient is independent of the batch size (the official code averages
over the batch too; the two agree for one sample).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import functools
from functools import cached_property
from typing import Callable, Mapping

import numpy as np
import torch
from torch import Tensor

from ssomotion.errors import ValueRangeError
from ssomotion.model.config import ACTIONS, FOOT_JOINTS, MOTION_DIM, NUM_JOINTS, GuidanceConfig, TermWeights
from ssomotion.model.inputs import ModelInput
from ssomotion.model.sdf import SceneSDF
from ssomotion.threads import torch_threads

#: Vertex keypoints of the body model used as the lowest foot points (toes and heels).
FOOT_KEYPOINTS = ("left_big_toe", "left_small_toe", "left_heel", "right_big_toe", "right_small_toe", "right_heel")


class BodyPoints:
    """The body model as the guidance sees it: joints by forward kinematics, and a few
    surface points (spread over the body, plus toes and heels) of the posed mesh, both
    from one 22-joint pass (:class:`~ssomotion.body.model.PointSkinner`).

    Args:
        body: a :class:`~ssomotion.body.model.BodyModel` (``joints(params)``, ``forward(params)``,
            ``extra_vertex_ids``, ``rest_vertices()``).
        num_surface: surface points, picked by farthest-point sampling of the rest mesh
            (the official code uses the 67 SSM2 markers).
    """

    def __init__(self, body, num_surface: int = 96):
        from ssomotion.body.skeleton import EXTRA_JOINT_NAMES

        self.body = body
        rest = body.rest_vertices().detach().cpu().numpy()
        self.surface_ids = torch.as_tensor(farthest_points(rest, num_surface))
        extra = body.extra_vertex_ids.cpu()
        self.foot_ids = extra[[EXTRA_JOINT_NAMES.index(n) for n in FOOT_KEYPOINTS]].clone()
        self._skinner = point_skinner(body, torch.cat([self.surface_ids, self.foot_ids]))

    def joints(self, params: Tensor) -> Tensor:
        """``(N, 69) -> (N, 22, 3)``."""
        return self.body.joints(params)

    def points(self, params: Tensor, ids: Tensor) -> Tensor:
        """``(N, 69) -> (N, len(ids), 3)`` posed mesh vertices ``ids`` (mean shape)."""
        return posed_vertices(self.body, params, ids)

    def pose(self, params: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """``(N, 69)`` -> joints ``(N, 22, 3)``, surface points ``(N, P, 3)`` and foot points
        ``(N, 6, 3)`` in one forward-kinematics pass."""
        if self._skinner is None:
            ids = torch.cat([self.surface_ids, self.foot_ids])
            joints, pts = self.joints(params), self.points(params, ids)
        else:
            joints, pts = self._skinner(params)
        k = len(self.surface_ids)
        return joints, pts[:, :k], pts[:, k:]


@functools.lru_cache(maxsize=16)
def body_points(body, num_surface: int = 96) -> BodyPoints:
    """A shared :class:`BodyPoints` of ``body`` (farthest-point sampling of the rest mesh
    and the skinner's set-up cost 30-40 ms; rollouts and evaluations reuse it: the same
    object for the same body and count)."""
    return BodyPoints(body, num_surface)


def point_skinner(body, ids: Tensor):
    """A :class:`~ssomotion.body.model.PointSkinner` for ``body``, or None when ``body`` is
    not a :class:`~ssomotion.body.model.BodyModel` (then full forward passes are used)."""
    from ssomotion.body.model import BodyModel, PointSkinner

    return PointSkinner(body, ids) if isinstance(body, BodyModel) else None


def posed_vertices(body, params: Tensor, ids: Tensor) -> Tensor:
    """Mesh vertices ``ids`` of ``body`` posed by ``params (N, 69)`` -> ``(N, K, 3)``: the
    body model's skinning of those vertices only (:class:`~ssomotion.body.model.PointSkinner`),
    ~50x cheaper than skinning the whole mesh. Equal to ``body(params).vertices[:, ids]``
    (tested); other body objects are posed whole."""
    skinner = point_skinner(body, ids)
    if skinner is None:
        return body(params).vertices[:, ids]
    return skinner(params)[1]


def farthest_points(points: np.ndarray, k: int) -> np.ndarray:
    """``(k,) int64`` indices of ``k`` points spread over ``points (N, 3)`` (greedy farthest
    point sampling from the lowest-index point; deterministic). The first ``m`` of ``k`` are
    the ``m`` points of a shorter run, so a run is resumed where the longest one on the same
    points stopped (the body's 96, 192 and 768 surface samples cost one run of 768)."""
    points = np.asarray(points, np.float64)
    k = min(k, len(points))
    key = (points.shape, hash(points.tobytes()))
    chosen, dist = _FPS_RUNS.get(key, (np.zeros(1, np.int64), np.full(len(points), np.inf)))
    if len(chosen) < k:
        start = len(chosen)
        chosen = np.concatenate([chosen, np.zeros(k - start, np.int64)])
        dist = dist.copy()
        for i in range(start, k):
            d = points - points[chosen[i - 1]]
            dist = np.minimum(dist, np.einsum("ij,ij->i", d, d))  # squared: the same argmax
            chosen[i] = int(np.argmax(dist))
        _FPS_RUNS[key] = (chosen, dist)
    return chosen[:k].copy()


#: The longest farthest-point run per point set: ``{key: (indices, squared distances)}``.
_FPS_RUNS: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}


def temporal_basis(frames: int, free_from: int = 0, spacing: float = 6.0, dtype=torch.float32,
                   device=None, free_to: int | None = None) -> Tensor:
    """``(T, K)`` orthonormal columns spanning smooth displacements of a clip of ``frames``
    frames that are zero on the fixed frames ``< free_from`` and ``>= free_to`` (*ours*).

    The columns are cubic B-spline bumps (support ``4 * spacing`` frames) with knots every
    ``spacing`` frames over the free part and one spacing beyond it, each multiplied by
    smoothstep gates that rise from 0 at the last fixed frame to 1 one spacing later (and
    fall likewise before ``free_to``), so a displacement leaves and rejoins the fixed frames
    with zero velocity; then orthonormalised (QR). ``Q @ Q.T`` is the projection that turns
    a per-frame push into a smooth one; ``K`` is about ``free frames / spacing + 2`` (0 when
    nothing is free). ``free_to`` None: free to the end.
    """
    if spacing <= 0:
        raise ValueRangeError(f"temporal basis spacing must be > 0 frames, got {spacing}")
    lo = max(int(free_from), 0)
    hi = frames if free_to is None else min(int(free_to), frames)
    if lo >= hi:
        return torch.zeros(frames, 0, dtype=dtype, device=device)
    t = torch.arange(frames, dtype=torch.float64)

    def rise(u: Tensor) -> Tensor:
        u = torch.clamp(u, 0, 1)
        return u * u * (3 - 2 * u)

    gate = torch.ones_like(t)
    if lo > 0:
        gate = gate * rise((t - (lo - 1)) / spacing)
    if hi < frames:
        gate = gate * rise((hi - t) / spacing)
    centres = torch.arange(lo - 1.0, hi + 2 * spacing, spacing, dtype=torch.float64)
    u = ((t[:, None] - centres[None]) / spacing).abs()  # (T, C)
    bump = torch.where(u < 1, 2 / 3 - u**2 + u**3 / 2, torch.where(u < 2, (2 - u) ** 3 / 6, torch.zeros_like(u)))
    cols = bump * gate[:, None]
    cols = cols[:, cols.norm(dim=0) > 1e-6]
    if cols.shape[1] == 0:
        return torch.zeros(frames, 0, dtype=dtype, device=device)
    q, r = torch.linalg.qr(cols)
    keep = r.diagonal().abs() > 1e-8 * r.diagonal().abs().max()
    return q[:, keep].to(dtype=dtype, device=device)


@dataclass
class GuidanceTargets:
    """What the guidance steers towards, for a batch of B samples.

    Attributes:
        action: ``(B,) int64`` (selects each sample's term weights).
        hint: ``(B, T, 22, 3)`` joint targets in the motion frame, ``hint_mask (B, T, 22) bool``.
        xy_hint: ``(B, T, 22, 3)`` horizontal targets (z ignored), ``xy_hint_mask (B, T, 22)``.
        sdf: the scene's SDF (world frame), or None.
        to_world: ``(R (B, 3, 3), t (B, 3))`` motion frame -> world (the frame of ``sdf``
            and ``floor_z``); None = the motion frame is the world.
        floor_z: ``(B,)`` floor height in the world frame, or None.
    """

    action: Tensor
    hint: Tensor | None = None
    hint_mask: Tensor | None = None
    xy_hint: Tensor | None = None
    xy_hint_mask: Tensor | None = None
    sdf: SceneSDF | None = None
    to_world: tuple[Tensor, Tensor] | None = None
    floor_z: Tensor | None = None

    @classmethod
    def from_input(cls, inputs: ModelInput, sdf: SceneSDF | None = None, to_world: tuple[Tensor, Tensor] | None = None,
                   floor_z: Tensor | None = None) -> "GuidanceTargets":
        """The targets of a batch of :class:`~ssomotion.model.inputs.ModelInput`: its action
        and joint hints (no horizontal-only hints: ``xy_hint`` zero), in the scene ``sdf``
        reached by ``to_world``, over the floor ``floor_z``."""
        hint, mask = inputs.joint_hint, inputs.joint_hint_mask
        return cls(action=inputs.action, hint=hint, hint_mask=mask,
                   xy_hint=None if hint is None else torch.zeros_like(hint),
                   xy_hint_mask=None if mask is None else torch.zeros_like(mask),
                   sdf=sdf, to_world=to_world, floor_z=floor_z)

    def world(self, points: Tensor) -> Tensor:
        """Motion-frame points ``(B, ..., 3)`` to the world frame."""
        if self.to_world is None:
            return points
        rot, transl = self.to_world
        b = points.shape[0]
        flat = points.reshape(b, -1, 3) @ rot.to(points).transpose(1, 2) + transl.to(points)[:, None]
        return flat.reshape(points.shape)

    def max_hinted_frames(self) -> Tensor:
        """``(B,)`` the most frames any one joint is hinted on (0 without hints)."""
        counts = [m.sum(1).amax(-1) for m in (self.hint_mask, self.xy_hint_mask) if m is not None]
        if not counts:
            return torch.zeros(len(self.action))
        return torch.stack(counts).amax(0).float()


class BodyState:
    """Body quantities of a motion batch ``(B, T, 69)``, each computed on first use."""

    def __init__(self, motion: Tensor, points: BodyPoints):
        self.motion = motion
        self._points = points
        self.batch, self.frames = motion.shape[:2]

    def _flat(self) -> Tensor:
        return self.motion.reshape(-1, MOTION_DIM)

    @cached_property
    def _posed(self) -> tuple[Tensor, Tensor, Tensor]:
        joints, surface, feet = self._points.pose(self._flat())
        b, t = self.batch, self.frames
        return joints.reshape(b, t, NUM_JOINTS, 3), surface.reshape(b, t, -1, 3), feet.reshape(b, t, -1, 3)

    @property
    def joints(self) -> Tensor:
        """``(B, T, 22, 3)``."""
        return self._posed[0]

    @property
    def surface(self) -> Tensor:
        """``(B, T, P, 3)`` body surface points."""
        return self._posed[1]

    @property
    def feet(self) -> Tensor:
        """``(B, T, 6, 3)`` toe and heel points."""
        return self._posed[2]


Term = Callable[[BodyState, GuidanceTargets, GuidanceConfig], "Tensor | None"]


def hint_term(state: BodyState, tg: GuidanceTargets, cfg: GuidanceConfig) -> Tensor | None:
    if tg.hint is None or tg.hint_mask is None:
        return None
    diff = (state.joints - tg.hint.to(state.joints)) * tg.hint_mask[..., None].to(state.joints)
    return diff.flatten(2).norm(dim=-1).sum(1)


def xy_hint_term(state: BodyState, tg: GuidanceTargets, cfg: GuidanceConfig) -> Tensor | None:
    if tg.xy_hint is None or tg.xy_hint_mask is None:
        return None
    j = state.joints[..., :2]
    diff = (j - tg.xy_hint[..., :2].to(j)) * tg.xy_hint_mask[..., None].to(j)
    return diff.flatten(2).norm(dim=-1).sum(1)


def smoothness_term(state: BodyState, tg: GuidanceTargets, cfg: GuidanceConfig) -> Tensor:
    vel = (state.joints[:, 1:] - state.joints[:, :-1]) * cfg.fps
    acc = (vel[:, 1:] - vel[:, :-1]) * cfg.fps
    return torch.relu(acc.norm(dim=-1) - cfg.smoothness_acc_tol).mean(dim=(1, 2))


def skating_term(state: BodyState, tg: GuidanceTargets, cfg: GuidanceConfig) -> Tensor:
    feet = state.joints[:, :, list(FOOT_JOINTS)]
    speed = (feet[:, 1:] - feet[:, :-1]).norm(dim=-1) * cfg.fps  # (B, T-1, 4)
    return torch.relu(speed.amin(-1) - cfg.skating_vel_tol).mean(1)


def penetration_term(state: BodyState, tg: GuidanceTargets, cfg: GuidanceConfig) -> Tensor | None:
    if tg.sdf is None:
        return None
    sdf = tg.sdf.query(tg.world(state.surface))
    return torch.relu(-sdf - cfg.penetration_tol).sum(2).mean(1)


def foot_contact_term(state: BodyState, tg: GuidanceTargets, cfg: GuidanceConfig) -> Tensor | None:
    if tg.floor_z is None:
        return None
    lowest = tg.world(state.feet)[..., 2].amin(-1)  # (B, T)
    return torch.relu((lowest - tg.floor_z.to(lowest)[:, None]).abs() - cfg.foot_contact_tol).mean(1)


#: Terms that pull the body to targets (smoothed over the clip when refining).
GOAL_TERMS = frozenset({"hint", "xy_hint"})

#: Term functions by the name of their weight in :class:`TermWeights`.
DEFAULT_TERMS: dict[str, Term] = {
    "hint": hint_term,
    "xy_hint": xy_hint_term,
    "smoothness": smoothness_term,
    "skating": skating_term,
    "penetration": penetration_term,
    "foot_contact": foot_contact_term,
}


@dataclass
class SceneGuidance:
    """Guidance for one batch: config, body, targets and the terms (pluggable).

    ``terms`` maps a weight name of :class:`TermWeights` (or any name, with a weight in
    ``extra_weights``) to a term function. ``smooth_frames`` is the knot spacing, in frames,
    of the temporal basis the final refinement moves the non-goal terms in
    (:meth:`refine`, *ours*: 6 frames = 0.2 s, so the shortest displacement it can make
    rises and falls over about half a second). ``refine_actions``: the actions whose samples
    get the final refinement (the other rows of a batch come back as they are; *ours*, the
    rollout leaves sits and lie-downs to its landing and whole-motion refinement).
    """

    cfg: GuidanceConfig
    body: BodyPoints
    targets: GuidanceTargets
    terms: Mapping[str, Term] = field(default_factory=lambda: dict(DEFAULT_TERMS))
    extra_weights: Mapping[str, float] = field(default_factory=dict)
    smooth_frames: float = 6.0
    refine_actions: tuple[str, ...] = ACTIONS

    def _weights(self, name: str, device) -> Tensor:
        """``(B,)`` the weight of term ``name`` for each sample's action."""
        if name in self.extra_weights:
            return torch.full((len(self.targets.action),), float(self.extra_weights[name]), device=device)
        if name not in TermWeights.__dataclass_fields__:
            raise ValueRangeError(f"guidance term {name!r} has no weight; give it in extra_weights")
        return torch.tensor([getattr(self.cfg.for_action(a), name) for a in self.targets.action.tolist()], device=device)

    def losses(self, motion: Tensor) -> dict[str, Tensor]:
        """Weighted per-sample terms ``{name: (B,)}`` of ``motion (B, T, 69)``, and ``total``."""
        state = BodyState(motion, self.body)
        out: dict[str, Tensor] = {}
        total = torch.zeros(motion.shape[0], dtype=motion.dtype, device=motion.device)
        for name, term in self.terms.items():
            w = self._weights(name, motion.device).to(motion.dtype)
            if not bool((w > 0).any()):
                continue
            value = term(state, self.targets, self.cfg)
            if value is None:
                continue
            out[name] = w * value
            total = total + out[name]
        out["total"] = total
        return out

    def scale(self, device) -> Tensor:
        """``(B,)`` step scale: ``scale_numerator / max(1, most hinted frames)``."""
        return self.cfg.scale_numerator / self.targets.max_hinted_frames().to(device).clamp_min(1.0)

    def refine(self, x: Tensor, free_from: int = 0, iterations: int | None = None) -> Tensor:
        """``iterations`` (default ``cfg.final_iterations``) further guidance steps on the
        finished sample ``x (B, T, 69)`` at the variance floor (OmniControl runs many
        guidance iterations in its last steps; *the smoothing is ours*).

        No step moves a frame on its own: the goal terms' gradient (``hint``, ``xy_hint``)
        is projected onto a smooth ramp over frames ``free_from .. T-1`` (smoothstep: 0
        before, 1 at the last frame) and rescaled to the plain step's size, so a pull on
        the last frame bends the whole free part of the clip; the other terms' gradient
        (penetration, contact, skating, smoothness) is projected onto the smooth temporal
        basis of :func:`temporal_basis` (B-spline bumps every :attr:`smooth_frames` frames,
        zero on the history) before it is clipped, so a push on one frame moves its
        neighbours with it (one smooth displacement field over time). Each per-frame push
        used to be applied as is, and 16 of them of up to ``max_step`` per number dragged
        single frames 0.5 m under the floor (issue 14). Frames before ``free_from``
        (history) are not moved. Runs on one torch thread (:mod:`ssomotion.threads`: its
        small ops are faster so)."""
        n = self.cfg.final_iterations if iterations is None else iterations
        if n <= 0 or not self.refined.any():
            return x
        with torch_threads(1):
            return self._refine(x, free_from, n)

    def _refine(self, x: Tensor, free_from: int, n: int) -> Tensor:
        frames = x.shape[1]
        tau = torch.clamp((torch.arange(frames, dtype=x.dtype, device=x.device) - (free_from - 1)) / max(frames - free_from, 1), 0, 1)
        ramp = tau * tau * (3 - 2 * tau)  # smoothstep: no velocity jump where it starts
        q = (ramp / ramp.norm().clamp_min(1e-12))[:, None]  # (T, 1)
        basis = temporal_basis(frames, free_from, self.smooth_frames, dtype=x.dtype, device=x.device)  # (T, K)
        scale = self.scale(x.device).to(x.dtype).reshape(-1, 1, 1) * self.cfg.min_variance
        for _ in range(n):
            with torch.enable_grad():
                xv = x.detach().requires_grad_(True)
                terms = self.losses(xv)
                goal = sum((v for k, v in terms.items() if k in GOAL_TERMS), torch.zeros_like(terms["total"]))
                local = terms["total"] - goal
                if not terms["total"].requires_grad:
                    break
                g_goal = torch.autograd.grad(goal.sum(), xv, retain_graph=True, allow_unused=True)[0] if goal.requires_grad else None
                g_local = torch.autograd.grad(local.sum(), xv, allow_unused=True)[0] if local.requires_grad else None
            step = torch.zeros_like(x)
            if g_goal is not None:
                raw = self._clip(scale * g_goal)
                smooth = torch.einsum("tk,sk,bsd->btd", q, q, raw)  # projection onto the ramp
                gain = raw.abs().flatten(1).amax(1) / smooth.abs().flatten(1).amax(1).clamp_min(1e-12)
                step = step + gain.reshape(-1, 1, 1) * smooth
            if g_local is not None and basis.shape[1] > 0:
                step = step + self._clip(torch.einsum("tk,sk,bsd->btd", basis, basis, scale * g_local))
            x = (x - step * self.refined.to(x.device, x.dtype).reshape(-1, 1, 1)).detach()
        return x

    def _clip(self, step: Tensor) -> Tensor:
        m = self.cfg.max_step
        return step if m <= 0 else step.clamp(-m, m)

    @cached_property
    def refined(self) -> Tensor:
        """``(B,) bool``: the samples whose action gets the final refinement (``refine_actions``)."""
        ids = [ACTIONS.index(a) for a in self.refine_actions]
        return torch.isin(self.targets.action.cpu(), torch.tensor(ids, dtype=torch.int64))

    @cached_property
    def stepped(self) -> Tensor:
        """``(B,) bool``: the samples whose action gets the per-step guidance
        (:attr:`GuidanceConfig.step_actions`)."""
        ids = [ACTIONS.index(a) for a in self.cfg.step_actions]
        return torch.isin(self.targets.action.cpu(), torch.tensor(ids, dtype=torch.int64))

    def apply(self, mean: Tensor, var: Tensor, t_next: int | None, model, cond, use_control: bool = True,
              x0: Tensor | None = None) -> tuple[Tensor, Tensor | None]:
        """One guidance step on the posterior mean ``(B, T, 69)``; returns the new mean and
        the loss ``(B,)`` before the step (None, and the mean as it is, when no sample's
        action is in ``step_actions``; the other samples of a mixed batch are not moved).
        ``var`` broadcasts to ``mean``; ``t_next`` is the timestep the mean belongs to (None
        at the last step); ``x0`` is this step's x0 prediction (used by ``via = "x0"``)."""
        if not self.stepped.any():
            return mean, None
        via = self.cfg.via
        with torch.enable_grad():
            if via == "x0" and x0 is not None:
                x = x0.detach().requires_grad_(True)
                pred = x
            else:
                x = mean.detach().requires_grad_(True)
                if via == "model" and t_next is not None:
                    t = torch.full((x.shape[0],), t_next, dtype=torch.int64, device=x.device)
                    pred = model(x, t, cond, use_control=use_control)
                else:
                    pred = x
            loss = self.losses(pred)["total"]
            if not loss.requires_grad:
                return mean, loss.detach()
            (grad,) = torch.autograd.grad(loss.sum(), x)
        var = var.clamp_min(self.cfg.min_variance)
        step = self.scale(mean.device).to(mean.dtype).reshape(-1, 1, 1) * var * grad
        step = self._clip(step) * self.stepped.to(mean.device, mean.dtype).reshape(-1, 1, 1)
        return (mean - step).detach(), loss.detach()
