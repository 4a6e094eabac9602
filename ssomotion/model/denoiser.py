"""The denoiser: an MDM-style transformer encoder (base) and its ControlNet-style control branch.

Tokens: one step token (timestep embedding + the action's learned vector) followed by the
T = 30 frame tokens (``Linear(69 -> L)`` of the noisy motion, plus the masked joint hint in
the base), sinusoidal positions, dropout, then ``layers`` post-norm transformer encoder
layers (GELU). The base reads out ``Linear(L -> 69)`` of the frame tokens: the predicted
clean motion x0.

The control branch is a second stack with its own input, step and action embeddings. Its
frame tokens get the joint hint, the direction attention and the scene attention
(:class:`~ssomotion.model.hints.GoalSceneCorrelation`); the output of each of its layers
passes a zero-initialised ``Linear(L, L)`` and is added to the output of the same base
layer. At initialisation the branch therefore changes nothing.

Shapes: ``x_t (B, T, 69)``, ``t (B,) int64`` (original timesteps 0..999), action ``(B,)
int64`` (see :data:`~ssomotion.model.config.ACTIONS`). The inputs it is conditioned on come
as a :class:`~ssomotion.model.inputs.ModelInput`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch
from torch import Tensor, nn

from ssomotion.errors import ValueRangeError
from ssomotion.model.config import HINT_DIM, NUM_JOINTS, DenoiserConfig, ModelConfig
from ssomotion.model.hints import CorrelationTokens, GoalSceneCorrelation, JointHintBlock
from ssomotion.model.inputs import ModelInput
from ssomotion.model.scene_encoder import scene_map_keys, zero_module


def sinusoid_table(n: int, dim: int) -> Tensor:
    """``(n, dim)`` sinusoidal encodings: sin on even, cos on odd channels (MDM / Vaswani)."""
    position = torch.arange(n, dtype=torch.float32)[:, None]
    div = torch.exp(torch.arange(0, dim, 2, dtype=torch.float32) * (-math.log(10000.0) / dim))
    pe = torch.zeros(n, dim)
    pe[:, 0::2] = torch.sin(position * div)
    pe[:, 1::2] = torch.cos(position * div)
    return pe


@dataclass
class Conditions:
    """Everything the denoiser is conditioned on, encoded once per sample.

    Attributes:
        action: ``(B,) int64``.
        joint_hint: ``(B, T, 66)`` hinted joint positions, zero where not given.
        joint_frames: ``(B, T) bool`` frames with at least one hinted joint.
        correlation: direction and scene tokens (control branch), or None.
    """

    action: Tensor
    joint_hint: Tensor
    joint_frames: Tensor
    correlation: CorrelationTokens | None = None
    _memo: dict = field(default_factory=dict, repr=False, compare=False)

    def memo(self, key, compute):
        """``compute()`` once per conditions object (e.g. a joint-hint embedding, which no
        denoising step changes): sampling calls the denoiser 50+ times on the same conditions."""
        if key not in self._memo:
            self._memo[key] = compute()
        return self._memo[key]


def model_input(inputs: "ModelInput") -> "ModelInput":
    """``inputs`` when it is a :class:`~ssomotion.model.inputs.ModelInput`; anything else is
    a one-line error (a batch dict in the corpus layout is read by
    :meth:`ModelInput.from_batch`, once, where it is collated)."""
    if not isinstance(inputs, ModelInput):
        raise ValueRangeError(f"model inputs must be a ModelInput (ModelInput.from_batch(batch) reads a batch dict), "
                              f"got {type(inputs).__name__}")
    return inputs


def joint_hint_inputs(inputs: "ModelInput", batch_size: int, frames: int, device,
                      dtype=torch.float32) -> tuple[Tensor, Tensor]:
    """The flat joint hint ``(B, T, 66)`` and its frame mask ``(B, T) bool`` of a
    :class:`~ssomotion.model.inputs.ModelInput`.

    Reads ``joint_hint`` ``(B, T, 22, 3)`` (or ``(B, T, 66)``) and ``joint_hint_mask``
    ``(B, T, 22) bool``; without a mask a joint counts as given when its xyz is non-zero
    (the official rule); without a hint, nothing is given.
    """
    hint = model_input(inputs).joint_hint
    if hint is None:
        return torch.zeros(batch_size, frames, HINT_DIM, device=device, dtype=dtype), torch.zeros(batch_size, frames, dtype=torch.bool, device=device)
    hint = hint.to(device=device, dtype=dtype).reshape(batch_size, frames, NUM_JOINTS, 3)
    mask = inputs.joint_hint_mask
    mask = (hint.abs().sum(-1) != 0) if mask is None else mask.to(device=device, dtype=torch.bool).reshape(batch_size, frames, NUM_JOINTS)
    return (hint * mask[..., None]).reshape(batch_size, frames, HINT_DIM), mask.any(-1)


class MotionStack(nn.Module):
    """One MDM transformer encoder with its input, step and action embeddings.

    tokens: ``frames (B, T, L)``, ``t (B,)``, ``action (B,)`` -> ``(B, 1 + T, L)``;
    forward: ``(B, 1 + T, L)`` -> the output of every layer, a list of ``layers`` tensors
    ``(B, 1 + T, L)``; with ``control`` (one tensor per layer), each is added to the output
    of its layer before the next layer runs.
    """

    def __init__(self, cfg: DenoiserConfig):
        super().__init__()
        latent = cfg.latent
        self.input = nn.Linear(cfg.motion_dim, latent)
        self.register_buffer("pe", sinusoid_table(cfg.max_timesteps, latent), persistent=False)
        self.time = nn.Sequential(nn.Linear(latent, latent), nn.SiLU(), nn.Linear(latent, latent))
        self.action = nn.Parameter(torch.randn(cfg.num_actions, latent))
        self.dropout = nn.Dropout(cfg.dropout)
        self.layers = nn.ModuleList(
            nn.TransformerEncoderLayer(latent, cfg.heads, cfg.ff, cfg.dropout, activation=cfg.activation, batch_first=True)
            for _ in range(cfg.layers)
        )

    def step_token(self, t: Tensor, action: Tensor) -> Tensor:
        """``(B, L)``: the timestep embedding plus the action's vector."""
        return self.time(self.pe[t.long()]) + self.action[action.long()]

    def tokens(self, frames: Tensor, t: Tensor, action: Tensor) -> Tensor:
        seq = torch.cat([self.step_token(t, action)[:, None], frames], dim=1)
        return self.dropout(seq + self.pe[: seq.shape[1]])

    def forward(self, seq: Tensor, control: list[Tensor] | None = None) -> list[Tensor]:
        outs = []
        for i, layer in enumerate(self.layers):
            seq = layer(seq)
            if control is not None:
                seq = seq + control[i]
            outs.append(seq)
        return outs


class BaseDenoiser(nn.Module):
    """The base MDM: ``x_t (B, T, 69)``, ``t (B,)``, :class:`Conditions` -> x0 ``(B, T, 69)``."""

    def __init__(self, cfg: DenoiserConfig):
        super().__init__()
        self.stack = MotionStack(cfg)
        self.joint_hint = JointHintBlock(cfg.latent) if cfg.base_joint_hint else None
        self.output = nn.Linear(cfg.latent, cfg.motion_dim)

    def forward(self, x_t: Tensor, t: Tensor, cond: Conditions, control: list[Tensor] | None = None) -> Tensor:
        frames = self.stack.input(x_t)
        if self.joint_hint is not None:
            frames = frames + cond.memo(("base_hint", id(self)), lambda: self.joint_hint(cond.joint_hint, cond.joint_frames))
        out = self.stack(self.stack.tokens(frames, t, cond.action), control)[-1]
        return self.output(out[:, 1:])


class ControlBranch(nn.Module):
    """The control branch: ``x_t``, ``t``, :class:`Conditions` -> one control tensor
    ``(B, 1 + T, L)`` per base layer (zero at initialisation)."""

    def __init__(self, cfg: DenoiserConfig, model_cfg: ModelConfig, table: Tensor):
        super().__init__()
        self.stack = MotionStack(cfg)
        self.joint_hint = JointHintBlock(cfg.latent)
        self.correlation = GoalSceneCorrelation(cfg, model_cfg.scene, table)
        self.zero_linears = nn.ModuleList(zero_module(nn.Linear(cfg.latent, cfg.latent)) for _ in range(cfg.layers))

    def forward(self, x_t: Tensor, t: Tensor, cond: Conditions) -> list[Tensor]:
        motion = self.stack.input(x_t)
        frames = motion + cond.memo(("control_hint", id(self)), lambda: self.joint_hint(cond.joint_hint, cond.joint_frames))
        if cond.correlation is not None:
            frames = frames + self.correlation(motion, cond.correlation)
        outs = self.stack(self.stack.tokens(frames, t, cond.action))
        return [lin(h) for lin, h in zip(self.zero_linears, outs)]


class SSOMotionModel(nn.Module):
    """Base denoiser, plus the control branch when ``cfg.control``.

    Args:
        cfg: the model configuration.
        table: ``(num_classes, C_h)`` label table (needed with the control branch).

    Use :meth:`encode_conditions` once per batch (it encodes the scene and the direction,
    which do not change over the denoising steps), then call the model per step:
    ``model(x_t, t, cond) -> x0 (B, T, 69)``.
    """

    def __init__(self, cfg: ModelConfig, table: Tensor | None = None):
        super().__init__()
        self.cfg = cfg
        d = cfg.denoiser
        self.base = BaseDenoiser(d)
        self.control: ControlBranch | None = None
        if cfg.control:
            if table is None:
                raise ValueRangeError("the control branch needs the label table (num_classes, C_h)")
            table = torch.as_tensor(table)
            if tuple(table.shape) != (cfg.num_classes, cfg.table_dim):
                raise ValueRangeError(f"label table has shape {tuple(table.shape)}, the model expects {(cfg.num_classes, cfg.table_dim)}")
            self.control = ControlBranch(d, cfg, table)

    @property
    def num_frames(self) -> int:
        return self.cfg.denoiser.num_frames

    @property
    def motion_dim(self) -> int:
        return self.cfg.denoiser.motion_dim

    @property
    def device(self) -> torch.device:
        return self.base.output.weight.device

    def encode_conditions(self, inputs: ModelInput) -> Conditions:
        """Conditions from a :class:`~ssomotion.model.inputs.ModelInput` (a batch dict in the
        collated corpus layout is read by :meth:`ModelInput.from_batch` first): its action,
        joint hint and, for the control branch, direction hint and scene maps (without maps or
        ``scene_valid``: no scene). Its known frames are the diffusion's, not read here."""
        inputs = model_input(inputs)
        dev = self.device
        action = inputs.action.to(dev).long().reshape(-1)
        b, frames = action.shape[0], self.num_frames
        hint, hint_frames = joint_hint_inputs(inputs, b, frames, dev)
        corr = None
        if self.control is not None:
            direction = inputs.dir_hint
            direction = torch.zeros(b, HINT_DIM, device=dev) if direction is None else direction.to(dev).float().reshape(b, HINT_DIM)
            has_maps = inputs.has_scene
            valid = inputs.scene_valid.to(dev).float().reshape(b) if has_maps else torch.zeros(b, device=dev)
            maps = {k: inputs.maps[k].to(dev) for k in scene_map_keys()} if has_maps else None
            corr = self.control.correlation.tokens(direction, valid, maps)
        return Conditions(action=action, joint_hint=hint, joint_frames=hint_frames, correlation=corr)

    def forward(self, x_t: Tensor, t: Tensor, cond: Conditions | ModelInput, use_control: bool = True) -> Tensor:
        if not isinstance(cond, Conditions):
            cond = self.encode_conditions(cond)
        control = self.control(x_t, t, cond) if (use_control and self.control is not None) else None
        return self.base(x_t, t, cond, control)

    def init_control_from_base(self) -> None:
        """ControlNet initialisation: the control stack (and its joint hint block) start as
        a copy of the base's; the zero linears keep the branch a no-op."""
        if self.control is None:
            return
        self.control.stack.load_state_dict(self.base.stack.state_dict())
        if self.base.joint_hint is not None:
            self.control.joint_hint.load_state_dict(self.base.joint_hint.state_dict())
