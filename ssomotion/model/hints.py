"""Hint blocks and the goal-directed human-scene correlation.

- :class:`JointHintBlock`: a per-frame joint hint ``(B, T, 66)`` (xyz of the 22 joints,
  zero where not given) -> ``(B, T, L)`` through 66 -> L -> L -> L -> L linears (last one
  zero-initialised), zeroed on frames without any hinted joint.
- :class:`DirectionHintBlock`: the direction hint ``(B, 66)`` -> the same 4-linear stack
  -> ``num_tokens`` tokens of ``L / num_tokens``; frame-wise motion queries attend to them.
- :class:`SceneHintBlock`: the scene tokens of :class:`~ssomotion.model.scene_encoder.SceneEncoder`;
  the goal-directed motion feature attends to them.
- :class:`GoalSceneCorrelation`: ``dir = Attn(f_mot, dir_tokens) * dir_valid``,
  ``scene = Attn(f_mot + dir, scene_tokens) * scene_valid``, returning ``dir + scene``
  (the official code queries the scene with the *unmasked* direction result; masking it
  first means a missing direction hint contributes nothing at all).

The stacks have no activation between their linears, as in the official code. Attention:
4 heads, dropout 0.1, query width L, key/value width L / num_tokens (64 for L = 512).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor, nn

from ssomotion.model.config import HINT_DIM, DenoiserConfig, SceneEncoderConfig
from ssomotion.model.scene_encoder import SceneEncoder, zero_module


def hint_stack(in_dim: int, width: int, depth: int = 4) -> nn.Sequential:
    """``depth`` linears ``in_dim -> width -> ... -> width``, the last one zero-initialised."""
    dims = [in_dim] + [width] * depth
    layers = [nn.Linear(a, b) for a, b in zip(dims[:-1], dims[1:])]
    zero_module(layers[-1])
    return nn.Sequential(*layers)


class JointHintBlock(nn.Module):
    """forward: ``hint (B, T, 66)``, ``frame_mask (B, T) bool`` -> ``(B, T, L)``."""

    def __init__(self, latent: int, in_dim: int = HINT_DIM):
        super().__init__()
        self.mlp = hint_stack(in_dim, latent)

    def forward(self, hint: Tensor, frame_mask: Tensor) -> Tensor:
        return self.mlp(hint) * frame_mask[..., None].to(hint.dtype)


def cross_attention(latent: int, num_tokens: int, cfg: DenoiserConfig) -> nn.MultiheadAttention:
    """Queries of width ``latent`` attending to tokens of width ``latent / num_tokens``."""
    kv = latent // num_tokens
    return nn.MultiheadAttention(latent, cfg.attention_heads, dropout=cfg.attention_dropout, kdim=kv, vdim=kv, batch_first=True)


class DirectionHintBlock(nn.Module):
    """Direction hint -> tokens; motion queries attend to them.

    tokens: ``(B, 66) -> (B, num_tokens, L / num_tokens)``;
    forward: ``query (B, T, L)``, ``tokens`` -> ``(B, T, L)``.
    """

    def __init__(self, cfg: DenoiserConfig, num_tokens: int, in_dim: int = HINT_DIM):
        super().__init__()
        self.num_tokens = num_tokens
        self.mlp = hint_stack(in_dim, cfg.latent)
        self.attention = cross_attention(cfg.latent, num_tokens, cfg)

    def tokens(self, direction: Tensor) -> Tensor:
        return self.mlp(direction).reshape(direction.shape[0], self.num_tokens, -1)

    def forward(self, query: Tensor, tokens: Tensor) -> Tensor:
        return self.attention(query, tokens, tokens, need_weights=False)[0]


class SceneHintBlock(nn.Module):
    """Scene maps -> tokens (:class:`SceneEncoder`); queries attend to them.

    tokens: maps -> ``(B, num_tokens, L / num_tokens)``; forward: ``query (B, T, L)``,
    ``tokens`` -> ``(B, T, L)``.
    """

    def __init__(self, cfg: DenoiserConfig, scene_cfg: SceneEncoderConfig, table: Tensor):
        super().__init__()
        self.encoder = SceneEncoder(scene_cfg, cfg.latent, table)
        self.attention = cross_attention(cfg.latent, scene_cfg.num_tokens, cfg)

    def tokens(self, maps) -> Tensor:
        return self.encoder(maps)

    def forward(self, query: Tensor, tokens: Tensor) -> Tensor:
        return self.attention(query, tokens, tokens, need_weights=False)[0]


@dataclass
class CorrelationTokens:
    """What the correlation needs that does not depend on the noisy motion (computed once
    per sample, reused over all denoising steps).

    Attributes:
        direction: ``(B, num_tokens, L / num_tokens)`` direction tokens.
        direction_valid: ``(B,)`` 1 where a direction hint is given (non-zero), else 0.
        scene: ``(S, num_tokens, L / num_tokens)`` scene tokens of the S samples with a
            scene, or None when no sample has one.
        scene_index: ``(S,) int64`` their rows in the batch.
        scene_valid: ``(S,)`` their ``scene_valid`` values.
    """

    direction: Tensor
    direction_valid: Tensor
    scene: Tensor | None
    scene_index: Tensor
    scene_valid: Tensor


class GoalSceneCorrelation(nn.Module):
    """Goal-directed human-scene correlation (direction attention, then scene attention).

    forward: ``motion (B, T, L)``, :class:`CorrelationTokens` -> ``(B, T, L)``, zero for the
    direction part where no direction is given and for the scene part where
    ``scene_valid == 0`` (those samples' maps are not even encoded).
    """

    def __init__(self, cfg: DenoiserConfig, scene_cfg: SceneEncoderConfig, table: Tensor):
        super().__init__()
        self.direction = DirectionHintBlock(cfg, scene_cfg.num_tokens)
        self.scene = SceneHintBlock(cfg, scene_cfg, table)

    def tokens(self, direction_hint: Tensor, scene_valid: Tensor, maps) -> CorrelationTokens:
        """direction_hint ``(B, 66)``, scene_valid ``(B,)``, maps: the 15 plane tensors
        (``(B, ...)``; only rows with ``scene_valid != 0`` are read)."""
        scene_valid = scene_valid.reshape(-1).to(direction_hint.dtype)
        index = torch.nonzero(scene_valid != 0).reshape(-1)
        scene = None
        if len(index) and maps is not None:
            subset = maps if len(index) == len(scene_valid) else {k: v.index_select(0, index.to(v.device)) for k, v in maps.items()}
            scene = self.scene.tokens(subset)
        return CorrelationTokens(
            direction=self.direction.tokens(direction_hint),
            direction_valid=(direction_hint.abs().sum(-1) != 0).to(direction_hint.dtype),
            scene=scene,
            scene_index=index,
            scene_valid=scene_valid.index_select(0, index),
        )

    def forward(self, motion: Tensor, tok: CorrelationTokens) -> Tensor:
        goal = self.direction(motion, tok.direction) * tok.direction_valid[:, None, None]
        out = goal
        if tok.scene is not None:
            i = tok.scene_index
            scene = self.scene(motion[i] + goal[i], tok.scene) * tok.scene_valid[:, None, None]
            out = out.index_add(0, i, scene)
        return out
