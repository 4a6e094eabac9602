"""Gaussian motion diffusion (MDM): cosine schedule, x0 prediction, fixed small variance.

Forward process ``q(x_t | x_0) = N(sqrt(abar_t) x_0, (1 - abar_t) I)``; the network predicts
x0 and the reverse step samples the posterior ``q(x_{t-1} | x_t, x0_hat)`` with its own
(fixed, small) variance ``beta~_t = beta_t (1 - abar_{t-1}) / (1 - abar_t)``.

Training loss per sample (frame-masked means): MSE over the 69 numbers + MSE over the
translation + ``lambda_vel`` x MSE of the joint velocities + ``lambda_foot`` x MDM's foot-contact
loss (predicted foot-joint velocities where the data's feet are planted), joints from the
differentiable forward kinematics of the body model.

Sampling (:meth:`GaussianDiffusion.denoise`) runs on a respaced chain of K timesteps
(K = 1000, 100, 50, 20, ...; ``ddpm`` ancestral or ``ddim``) and is an iterator: each step
yields a :class:`DenoiseStep` with the timestep, the current noisy motion and the predicted
x0, so a viewer can show the denoising step by step. Known frames (history, targets) are
written into the predicted x0 while ``t >= inpaint_min_t``; scene guidance
(:mod:`ssomotion.model.guidance`) nudges the posterior mean when given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable, Iterator, Sequence

import numpy as np
import torch
from torch import Tensor

from ssomotion.errors import ValueRangeError
from ssomotion.model.config import FOOT_JOINTS, FPS, NUM_JOINTS, TRANSL, DiffusionConfig, SamplerConfig
from ssomotion.model.denoiser import Conditions, SSOMotionModel
from ssomotion.model.inputs import ModelInput

if TYPE_CHECKING:
    from ssomotion.model.guidance import SceneGuidance

JointsFn = Callable[[Tensor], Tensor]  # (N, 69) -> (N, 22, 3)


# ---------------------------------------------------------------------------- schedules
def cosine_betas(steps: int, s: float = 0.008, max_beta: float = 0.999) -> np.ndarray:
    """``(steps,) float64`` betas of ``abar(t) = cos^2((t/T + s) / (1 + s) * pi / 2)``."""
    abar = lambda u: math.cos((u + s) / (1 + s) * math.pi / 2) ** 2  # noqa: E731
    return np.array([min(1 - abar((i + 1) / steps) / abar(i / steps), max_beta) for i in range(steps)], dtype=np.float64)


def linear_betas(steps: int) -> np.ndarray:
    """``(steps,) float64`` Ho et al.'s linear schedule, scaled to ``steps``."""
    scale = 1000 / steps
    return np.linspace(scale * 1e-4, scale * 0.02, steps, dtype=np.float64)


def space_timesteps(steps: int, count: int) -> np.ndarray:
    """``(count,) int64`` increasing timesteps evenly spread over ``[0, steps - 1]``,
    always including both ends (guided-diffusion's ``space_timesteps`` for one section)."""
    if not 1 <= count <= steps:
        raise ValueRangeError(f"sampling steps must lie in [1, {steps}], got {count}")
    if count == 1:
        return np.array([steps - 1], dtype=np.int64)
    stride = (steps - 1) / (count - 1)
    return np.array(sorted({round(i * stride) for i in range(count)}), dtype=np.int64)


@dataclass(frozen=True)
class Chain:
    """A (respaced) diffusion chain: per-step quantities as ``(K,) float64`` tensors.

    ``timesteps[k]`` is the original timestep of step k; step k's posterior goes to the
    timestep of step k - 1 (or to x0 for k = 0).
    """

    timesteps: Tensor  # (K,) int64
    betas: Tensor
    alphas_cumprod: Tensor
    alphas_cumprod_prev: Tensor
    posterior_variance: Tensor
    posterior_log_variance: Tensor  # clipped: step 0 uses step 1's value
    posterior_coef_x0: Tensor
    posterior_coef_xt: Tensor

    @classmethod
    def from_alphas_cumprod(cls, timesteps: np.ndarray, abar: np.ndarray) -> "Chain":
        abar = np.asarray(abar, dtype=np.float64)
        prev = np.append(1.0, abar[:-1])
        betas = 1 - abar / prev
        var = betas * (1 - prev) / (1 - abar)
        logvar = np.log(np.append(var[1], var[1:])) if len(var) > 1 else np.log(np.maximum(var, 1e-20))
        t = lambda a: torch.as_tensor(a, dtype=torch.float64)  # noqa: E731
        return cls(
            timesteps=torch.as_tensor(timesteps, dtype=torch.int64),
            betas=t(betas),
            alphas_cumprod=t(abar),
            alphas_cumprod_prev=t(prev),
            posterior_variance=t(var),
            posterior_log_variance=t(logvar),
            posterior_coef_x0=t(betas * np.sqrt(prev) / (1 - abar)),
            posterior_coef_xt=t((1 - prev) * np.sqrt(1 - betas) / (1 - abar)),
        )

    def __len__(self) -> int:
        return len(self.timesteps)


def _at(values: Tensor, k: Tensor, like: Tensor) -> Tensor:
    """``values[k]`` as ``like``'s dtype/device, broadcastable to ``like`` ``(B, ...)``."""
    v = values.to(like.device)[k.to(like.device)].to(like.dtype)
    return v.reshape(-1, *([1] * (like.dim() - 1)))


@dataclass
class DenoiseStep:
    """One reverse step.

    Attributes:
        index: step number, 0 .. K-1 in sampling order (K-1 = the last, t = 0).
        t: original timestep of ``x_t``.
        x_t: ``(B, T, 69)`` the noisy motion the step started from.
        x0: ``(B, T, 69)`` the predicted clean motion (known frames in-painted while
            ``t >= inpaint_min_t``).
        x_prev: ``(B, T, 69)`` the motion after the step (at the next timestep; the final
            sample after the last step).
        guidance_loss: ``(B,)`` the guidance loss of this step, or None.
    """

    index: int
    t: int
    x_t: Tensor
    x0: Tensor
    x_prev: Tensor
    guidance_loss: Tensor | None = None


def masked_mse(a: Tensor, b: Tensor, mask: Tensor) -> Tensor:
    """Per-sample mean of ``(a - b)^2`` over the frames where ``mask`` is set.

    a, b: ``(B, T, ...)``; mask: ``(B, T)`` -> ``(B,)``.
    """
    err = (a - b).pow(2).reshape(a.shape[0], a.shape[1], -1)
    m = mask.to(err.dtype)
    return (err.mean(-1) * m).sum(1) / m.sum(1).clamp_min(1)


class GaussianDiffusion:
    """Schedules, the training loss and the samplers.

    Args:
        cfg: :class:`DiffusionConfig` (T, schedule, loss weights).
    """

    def __init__(self, cfg: DiffusionConfig = DiffusionConfig()):
        self.cfg = cfg
        betas = cosine_betas(cfg.steps, cfg.cosine_s, cfg.max_beta) if cfg.schedule == "cosine" else linear_betas(cfg.steps)
        self.betas = betas
        self.alphas_cumprod = np.cumprod(1 - betas)
        self.chain = Chain.from_alphas_cumprod(np.arange(cfg.steps), self.alphas_cumprod)
        self._sqrt_abar = torch.as_tensor(np.sqrt(self.alphas_cumprod))
        self._sqrt_one_minus_abar = torch.as_tensor(np.sqrt(1 - self.alphas_cumprod))

    @property
    def num_timesteps(self) -> int:
        return self.cfg.steps

    # ------------------------------------------------------------------ forward process
    def q_sample(self, x0: Tensor, t: Tensor, noise: Tensor | None = None) -> Tensor:
        """``x_t ~ q(x_t | x0)``: x0 ``(B, ...)``, t ``(B,)`` original timesteps."""
        noise = torch.randn_like(x0) if noise is None else noise
        return _at(self._sqrt_abar, t, x0) * x0 + _at(self._sqrt_one_minus_abar, t, x0) * noise

    def q_posterior(self, x0: Tensor, x_t: Tensor, t: Tensor, chain: Chain | None = None) -> tuple[Tensor, Tensor, Tensor]:
        """Mean, variance and clipped log-variance of ``q(x_{prev} | x_t, x0)``; ``t`` are
        step indices of ``chain`` (the full chain: the original timesteps)."""
        c = chain or self.chain
        mean = _at(c.posterior_coef_x0, t, x_t) * x0 + _at(c.posterior_coef_xt, t, x_t) * x_t
        return mean, _at(c.posterior_variance, t, x_t), _at(c.posterior_log_variance, t, x_t)

    def respaced(self, steps: int) -> Chain:
        """The chain over ``steps`` evenly spaced timesteps (same ``abar`` at those steps)."""
        ts = space_timesteps(self.cfg.steps, steps)
        return Chain.from_alphas_cumprod(ts, self.alphas_cumprod[ts])

    # ------------------------------------------------------------------ training
    def training_losses(
        self,
        model: SSOMotionModel,
        x0: Tensor,
        cond: Conditions | ModelInput,
        t: Tensor,
        joints_fn: JointsFn,
        frame_mask: Tensor | None = None,
        noise: Tensor | None = None,
    ) -> dict[str, Tensor]:
        """Per-sample loss terms ``(B,)``: ``mse`` (69 numbers), ``transl_mse``, ``vel_mse``
        (joint velocities, m/frame), ``foot_mse`` (predicted foot-joint velocities, m/frame,
        on the frames where the data's foot joint moves slower than
        ``cfg.foot_contact_speed``; summed over the 4 foot joints) and their weighted sum
        ``loss``.

        x0: ``(B, T, 69)`` clean motion; t: ``(B,)`` timesteps; joints_fn: differentiable
        ``(N, 69) -> (N, 22, 3)`` forward kinematics; frame_mask: ``(B, T)`` valid frames;
        cond: the inputs (encoded in the model's forward, so a DDP wrapper sees every
        parameter's gradient) or their conditions.
        """
        b, frames, _ = x0.shape
        mask = torch.ones(b, frames, dtype=torch.bool, device=x0.device) if frame_mask is None else frame_mask.bool()
        x_t = self.q_sample(x0, t, noise)
        pred = model(x_t, t, cond)
        terms = {"mse": masked_mse(pred, x0, mask), "transl_mse": masked_mse(pred[..., TRANSL], x0[..., TRANSL], mask)}
        zero = torch.zeros_like(terms["mse"])
        terms["vel_mse"], terms["foot_mse"] = zero, zero
        if self.cfg.lambda_vel > 0 or self.cfg.lambda_foot > 0:
            j_pred = joints_fn(pred.reshape(-1, pred.shape[-1])).reshape(b, frames, NUM_JOINTS, 3)
            with torch.no_grad():
                j_true = joints_fn(x0.reshape(-1, x0.shape[-1])).reshape(b, frames, NUM_JOINTS, 3)
            pair = mask[:, 1:] & mask[:, :-1]
            v_pred, v_true = j_pred[:, 1:] - j_pred[:, :-1], j_true[:, 1:] - j_true[:, :-1]  # (B, T-1, J, 3) m/frame
            if self.cfg.lambda_vel > 0:
                terms["vel_mse"] = masked_mse(v_pred, v_true, pair)
            if self.cfg.lambda_foot > 0:
                feet = list(FOOT_JOINTS)
                planted = v_true[:, :, feet].norm(dim=-1) * FPS < self.cfg.foot_contact_speed  # (B, T-1, 4)
                err = (v_pred[:, :, feet].pow(2).sum(-1) * planted).sum(-1)  # (B, T-1)
                m = pair.to(err.dtype)
                terms["foot_mse"] = (err * m).sum(1) / m.sum(1).clamp_min(1)
        terms["loss"] = (terms["mse"] + self.cfg.lambda_transl * terms["transl_mse"] + self.cfg.lambda_vel * terms["vel_mse"]
                         + self.cfg.lambda_foot * terms["foot_mse"])
        return terms

    def sample_timesteps(self, batch_size: int, generator: torch.Generator | None = None, device="cpu") -> Tensor:
        """``(B,) int64`` uniform training timesteps."""
        return torch.randint(0, self.cfg.steps, (batch_size,), generator=generator).to(device)

    # ------------------------------------------------------------------ sampling
    @torch.no_grad()
    def denoise(
        self,
        model: SSOMotionModel,
        cond: Conditions | ModelInput,
        sampler: SamplerConfig = SamplerConfig(),
        noise: Tensor | None = None,
        known: Tensor | None = None,
        known_mask: Tensor | None = None,
        guidance: "SceneGuidance | None" = None,
        generator: "torch.Generator | Sequence[torch.Generator] | None" = None,
        use_control: bool = True,
    ) -> Iterator[DenoiseStep]:
        """Iterate over the reverse process, one :class:`DenoiseStep` per step.

        Args:
            model: the denoiser (put in eval mode by the caller).
            cond: a :class:`~ssomotion.model.inputs.ModelInput` (encoded here; its
                ``known`` / ``known_mask`` in-paint unless ``known`` is given), or its
                conditions, ``model.encode_conditions(inputs)``.
            sampler: steps (respacing), method, in-painting threshold.
            noise: ``(B, T, 69)`` the starting x_T (default: standard normal).
            known: ``(B, T, 69)`` known motion (history, targets) and ``known_mask`` ``(B, T)``
                or ``(B, T, 69)`` bool: where it is known.
            guidance: scene guidance, or None for none.
            generator: for the starting noise and the per-step noise: one ``torch.Generator``
                (or None: torch's default) drawing the whole ``(B, T, 69)`` at once, or a
                sequence of B generators, one per batch row: row i's noise is then
                ``torch.randn((T, 69), generator=generator[i])``, so it does not depend on
                which other rows share the batch (a row gets the same noise as when sampled
                alone with the same generator).
        """
        if isinstance(cond, ModelInput):
            if known is None:
                known, known_mask = cond.known, cond.known_mask
            cond = model.encode_conditions(cond)
        b = cond.action.shape[0]
        shape = (b, model.num_frames, model.motion_dim)
        dev = model.device
        randn = _noise_source(generator, shape)
        x = randn().to(dev) if noise is None else noise.to(dev)
        if known is not None:
            known = known.to(dev, x.dtype)
            known_mask = known_mask.to(dev).bool()
            if known_mask.dim() == 2:
                known_mask = known_mask[..., None].expand(shape)
        chain = self.respaced(sampler.steps)
        for step, k in enumerate(reversed(range(len(chain)))):
            t_orig = int(chain.timesteps[k])
            kk = torch.full((b,), k, dtype=torch.int64, device=dev)
            t = torch.full((b,), t_orig, dtype=torch.int64, device=dev)
            x0 = model(x, t, cond, use_control=use_control)
            if known is not None and t_orig >= sampler.inpaint_min_t:
                x0 = torch.where(known_mask, known, x0)
            mean, logvar = self._step_mean(chain, sampler, x, x0, kk)
            g_loss = None
            if guidance is not None and t_orig >= guidance.cfg.min_t:
                t_next = int(chain.timesteps[k - 1]) if k > 0 else None
                mean, g_loss = guidance.apply(mean, logvar.exp(), t_next, model, cond, use_control=use_control, x0=x0)
            sigma = self._step_sigma(chain, sampler, kk, x, logvar)
            if k > 0:
                z = randn().to(dev)
                x_prev = mean + sigma * z
            else:
                x_prev = mean if guidance is None else guidance.refine(mean, free_from=_known_frames(known_mask))
            yield DenoiseStep(index=step, t=t_orig, x_t=x, x0=x0, x_prev=x_prev, guidance_loss=g_loss)
            x = x_prev

    def sample(self, *args, **kwargs) -> Tensor:
        """Run :meth:`denoise` to the end; return the final sample ``(B, T, 69)``."""
        last = None
        for last in self.denoise(*args, **kwargs):
            pass
        return last.x_prev

    def _step_mean(self, chain: Chain, sampler: SamplerConfig, x: Tensor, x0: Tensor, k: Tensor) -> tuple[Tensor, Tensor]:
        """Deterministic part of step ``k`` and the clipped posterior log-variance."""
        mean, _, logvar = self.q_posterior(x0, x, k, chain)
        if sampler.method == "ddim":
            abar, prev = _at(chain.alphas_cumprod, k, x), _at(chain.alphas_cumprod_prev, k, x)
            eps = (x - abar.sqrt() * x0) / (1 - abar).sqrt()
            sigma2 = self._ddim_sigma2(sampler.eta, abar, prev)
            mean = prev.sqrt() * x0 + (1 - prev - sigma2).clamp_min(0).sqrt() * eps
        return mean, logvar

    @staticmethod
    def _ddim_sigma2(eta: float, abar: Tensor, prev: Tensor) -> Tensor:
        return (eta**2) * (1 - prev) / (1 - abar) * (1 - abar / prev)

    def _step_sigma(self, chain: Chain, sampler: SamplerConfig, k: Tensor, x: Tensor, logvar: Tensor) -> Tensor:
        if sampler.method == "ddim":
            abar, prev = _at(chain.alphas_cumprod, k, x), _at(chain.alphas_cumprod_prev, k, x)
            return self._ddim_sigma2(sampler.eta, abar, prev).sqrt()
        return torch.exp(0.5 * logvar)


def _noise_source(generator: "torch.Generator | Sequence[torch.Generator] | None", shape: tuple[int, ...]
                  ) -> Callable[[], Tensor]:
    """A function drawing one ``shape = (B, T, D)`` standard-normal tensor on the CPU: from
    ``generator`` at once (one generator or None), or row i from ``generator[i]`` (a sequence
    of B generators)."""
    if generator is None or isinstance(generator, torch.Generator):
        return lambda: torch.randn(shape, generator=generator, device="cpu")
    gens = list(generator)
    if len(gens) != shape[0]:
        raise ValueRangeError(f"denoise: expected {shape[0]} generators (one per batch row), got {len(gens)}")
    if not all(isinstance(g, torch.Generator) for g in gens):
        raise ValueRangeError("denoise: every item of the generator sequence must be a torch.Generator")
    return lambda: torch.stack([torch.randn(shape[1:], generator=g, device="cpu") for g in gens])


def _known_frames(known_mask: Tensor | None) -> int:
    """Leading frames known in every sample (the history), 0 without in-painting."""
    if known_mask is None:
        return 0
    per_frame = known_mask.reshape(known_mask.shape[0], known_mask.shape[1], -1).all(-1).all(0)  # (T,)
    unknown = (~per_frame).nonzero()
    return int(unknown[0]) if len(unknown) else int(per_frame.shape[0])
