"""Scene comprehension: the five tri-plane RGB-Depth-Semantic maps -> 8 scene tokens.

One :class:`SharedEncoder` per modality (semantics, depth, colour) is shared by all five
planes. Its output goes through a zero-initialised linear per plane axis (the two x planes
share one, as do the two y planes; the down map has its own; official code), whose widths
split the modality's share of the latent: 1/8 for each x plane, 1/4 for each y plane and
for the down map (1/8 + 1/8 + 1/4 + 1/4 + 1/4 = 1). Each modality vector is reshaped to
``num_tokens`` tokens and the three are concatenated along the feature axis: for latent 512
that is 8 tokens of 32 (semantics) + 16 (depth) + 16 (colour) = 64.

Inputs per plane (the corpus layout, batched): ``{plane}_depth (B, H, W) float32`` metres,
``{plane}_rgb (B, H, W, 3) uint8``, ``{plane}_label (B, H, W) int64`` global vocabulary ids,
for ``plane`` in :data:`~ssomotion.occupancy.triplane.MODEL_PLANES` (the four side planes
are (81, 101), the down map (101, 101)).

Semantics: the shared ``Linear(C_h -> C_l)`` reduces the label *table* once per class,
then every pixel gathers its class row (``index_select``), so the reduction costs
``num_classes x C_h x C_l`` whatever the map size. Depth goes through
``exp(-d^2 / (2 sigma^2))``, colour is divided by 255. As in the official code there is no
activation or normalisation layer in the encoder.
"""

from __future__ import annotations

from typing import Mapping

import torch
from torch import Tensor, nn

from ssomotion.model.config import SceneEncoderConfig
from ssomotion.occupancy.triplane import MODEL_PLANES

#: Axis of each model plane: the planes of one axis share the per-axis linear.
PLANE_AXIS = {"neg_x": "x", "pos_x": "x", "neg_y": "y", "pos_y": "y", "down": "z"}
MODALITIES = ("semantic", "depth", "color")


def zero_module(module: nn.Module) -> nn.Module:
    """Zero every parameter of ``module`` in place and return it (ControlNet's zero init)."""
    with torch.no_grad():
        for p in module.parameters():
            p.zero_()
    return module


class SharedEncoder(nn.Module):
    """Conv(C->2C, k7, s2, p3), MaxPool(3, 2, 1), x + Conv3(Conv3(x)), Conv k5 s2 p2
    2C->4C->8C->F, then the spatial mean.

    ``ndim`` = 2 for tri-plane maps; 3 builds the volumetric variant of the paper's
    ablation (the SSO encoded without the tri-plane decomposition).

    forward: ``(N, C, *S) -> (N, F)``.
    """

    def __init__(self, in_channels: int, out_channels: int, ndim: int = 2):
        super().__init__()
        conv = {2: nn.Conv2d, 3: nn.Conv3d}[ndim]
        pool = {2: nn.MaxPool2d, 3: nn.MaxPool3d}[ndim]
        c = in_channels
        self.stem = nn.Sequential(conv(c, 2 * c, 7, stride=2, padding=3), pool(3, stride=2, padding=1))
        self.residual = nn.Sequential(conv(2 * c, 2 * c, 3, padding=1), conv(2 * c, 2 * c, 3, padding=1))
        self.head = nn.Sequential(
            conv(2 * c, 4 * c, 5, stride=2, padding=2),
            conv(4 * c, 8 * c, 5, stride=2, padding=2),
            conv(8 * c, out_channels, 5, stride=2, padding=2),
        )
        self.ndim = ndim

    def forward(self, x: Tensor) -> Tensor:
        if self.ndim == 2:  # channels-last convolutions are ~2x faster on CPU (oneDNN), same result
            x = x.contiguous(memory_format=torch.channels_last)
        x = self.stem(x)
        x = x + self.residual(x)
        x = self.head(x)
        return x.mean(dim=tuple(range(2, 2 + self.ndim)))


def plane_widths(share: int, cfg: SceneEncoderConfig) -> dict[str, int]:
    """Output width of each axis' linear: ``{"x": share/8, "y": share/4, "z": share/4}``."""
    widths = {"x": share * cfg.side_plane_fraction, "y": share * cfg.yz_plane_fraction, "z": share * cfg.yz_plane_fraction}
    total = 2 * widths["x"] + 2 * widths["y"] + widths["z"]
    if any(w != int(w) for w in widths.values()) or total != share:
        raise ValueError(f"modality share {share} does not split into the plane fractions {widths}")
    return {k: int(v) for k, v in widths.items()}


class ModalityEncoder(nn.Module):
    """A modality's shared encoder (``in_channels -> width``) and its zero-initialised
    per-axis linears (``width -> share fractions``).

    forward: five plane images ``{plane: (B, C, H, W)}`` -> ``(B, share)`` in
    :data:`MODEL_PLANES` order. Planes of equal shape are run as one batch.
    """

    def __init__(self, in_channels: int, width: int, share: int, cfg: SceneEncoderConfig):
        super().__init__()
        self.encoder = SharedEncoder(in_channels, width)
        widths = plane_widths(share, cfg)
        self.mapping = nn.ModuleDict({a: zero_module(nn.Linear(width, w)) for a, w in widths.items()})

    def forward(self, images: Mapping[str, Tensor]) -> Tensor:
        feats = _encode_grouped(self.encoder, images)
        return torch.cat([self.mapping[PLANE_AXIS[p]](feats[p]) for p in MODEL_PLANES], dim=1)


def _encode_grouped(encoder: nn.Module, images: Mapping[str, Tensor]) -> dict[str, Tensor]:
    """Run ``encoder`` once per group of planes that share an image shape (same result as
    one call per plane: the encoder is per-sample)."""
    groups: dict[tuple, list[str]] = {}
    for p in MODEL_PLANES:
        groups.setdefault(tuple(images[p].shape[1:]), []).append(p)
    out: dict[str, Tensor] = {}
    for planes in groups.values():
        b = images[planes[0]].shape[0]
        feats = encoder(torch.cat([images[p] for p in planes], dim=0))
        for i, p in enumerate(planes):
            out[p] = feats[i * b : (i + 1) * b]
    return out


class SceneEncoder(nn.Module):
    """Tri-plane maps -> scene tokens ``(B, num_tokens, latent / num_tokens)``.

    Args:
        cfg: the scene encoder settings.
        latent: the denoiser latent; the modalities take ``semantic/depth/color_share`` of it.
        table: ``(num_classes, C_h)`` label embedding table (row = global label id); kept as
            a non-persistent buffer (checkpoints record which table, see
            :mod:`ssomotion.model.checkpoint`).
    """

    def __init__(self, cfg: SceneEncoderConfig, latent: int, table: Tensor):
        super().__init__()
        self.cfg = cfg
        self.latent = latent
        self.register_buffer("table", torch.as_tensor(table, dtype=torch.float32), persistent=False)
        c_h = self.table.shape[1]
        self.semantic_channels = cfg.reduced_dim if cfg.dim_reduction else c_h
        self.reduce = nn.Linear(c_h, cfg.reduced_dim) if cfg.dim_reduction else nn.Identity()
        self.shares = {m: int(latent * getattr(cfg, f"{m}_share")) for m in MODALITIES}
        if sum(self.shares.values()) != latent or any(s % cfg.num_tokens for s in self.shares.values()):
            raise ValueError(f"latent {latent} does not split into modality shares divisible by {cfg.num_tokens} tokens")
        g = cfg.growth  # final widths as official: 16 x C_l (also without the reduction), 16 x 1, 16 x 3
        self.semantic = ModalityEncoder(self.semantic_channels, g * cfg.reduced_dim, self.shares["semantic"], cfg)
        self.depth = ModalityEncoder(1, g * 1, self.shares["depth"], cfg)
        self.color = ModalityEncoder(3, g * 3, self.shares["color"], cfg)

    @property
    def token_dim(self) -> int:
        return self.latent // self.cfg.num_tokens

    def reduced_table(self) -> Tensor:
        """``(num_classes, C_l)``: the label table through the shared reduction (one call)."""
        return self.reduce(self.table)

    def semantic_maps(self, maps: Mapping[str, Tensor]) -> dict[str, Tensor]:
        """``{plane: (B, C_l, H, W)}``: each pixel's row of the reduced table."""
        reduced = self.reduced_table()
        out = {}
        for p in MODEL_PLANES:
            label = maps[f"{p}_label"].long()
            b, h, w = label.shape
            out[p] = reduced.index_select(0, label.reshape(-1)).view(b, h, w, -1).permute(0, 3, 1, 2)
        return out

    def depth_maps(self, maps: Mapping[str, Tensor]) -> dict[str, Tensor]:
        """``{plane: (B, 1, H, W)}`` Gaussian-activated depth."""
        s = self.cfg.depth_sigma
        return {p: torch.exp(-maps[f"{p}_depth"].float()[:, None] ** 2 / (2 * s * s)) for p in MODEL_PLANES}

    def color_maps(self, maps: Mapping[str, Tensor]) -> dict[str, Tensor]:
        """``{plane: (B, 3, H, W)}`` colour in [0, 1]."""
        return {p: maps[f"{p}_rgb"].float().permute(0, 3, 1, 2) / self.cfg.color_scale for p in MODEL_PLANES}

    def forward(self, maps: Mapping[str, Tensor]) -> Tensor:
        """maps: the 15 ``{plane}_{depth|rgb|label}`` tensors -> ``(B, num_tokens, token_dim)``."""
        n = self.cfg.num_tokens
        parts = [
            self.semantic(self.semantic_maps(maps)),
            self.depth(self.depth_maps(maps)),
            self.color(self.color_maps(maps)),
        ]
        return torch.cat([v.reshape(v.shape[0], n, -1) for v in parts], dim=-1)


def scene_map_keys() -> tuple[str, ...]:
    """The 15 batch keys the scene encoder reads."""
    return tuple(f"{p}_{c}" for p in MODEL_PLANES for c in ("depth", "rgb", "label"))
