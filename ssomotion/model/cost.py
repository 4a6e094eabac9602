"""Cost of scene comprehension per sample: the paper's ablation of its two design choices.

Four variants of the scene encoder + its cross-attention (one sample, 30 motion queries):

- ``neither``: the SSO volume (X x Y x Z sensors) through 3-D shared encoders, full C_h
  semantics (semantics + colour; a volume has no depth map);
- ``bt_only``: bi-directional tri-plane decomposition, full C_h semantics;
- ``dimred_only``: the volume, semantics reduced to C_l = 16 first;
- ``both``: tri-planes and reduced semantics (the model).

Counted with :class:`torch.utils.flop_counter.FlopCounterMode` on meta tensors (no compute)
and reported in GFLOPs as the paper does: one multiply-add = one FLOP (fvcore's convention,
i.e. the flop counter's number halved). The paper's figures were measured on the official
code with latent 256 and CLIP (C_h = 512); :func:`cost_table` prints ours next to them.
"""

from __future__ import annotations

from typing import Mapping

import torch
from torch import Tensor, nn
from torch.utils.flop_counter import FlopCounterMode

from ssomotion.model.config import NUM_FRAMES, DenoiserConfig, SceneEncoderConfig
from ssomotion.model.hints import cross_attention
from ssomotion.model.scene_encoder import SceneEncoder, SharedEncoder, zero_module
from ssomotion.occupancy.config import DEFAULT_GRID, SensorGridConfig
from ssomotion.occupancy.triplane import MODEL_PLANES

VARIANTS = ("neither", "bt_only", "dimred_only", "both")
LABELS = {"neither": "neither", "bt_only": "BT decomposition only", "dimred_only": "dim. reduction only", "both": "both"}
#: The paper's Table (GFLOPs per sample).
PAPER_GFLOPS = {"neither": 20783.78, "bt_only": 421.73, "dimred_only": 21.21, "both": 0.49}


class VolumeSceneEncoder(nn.Module):
    """The ablation without the tri-plane decomposition: semantic and colour volumes
    ``(B, X, Y, Z)`` labels / ``(B, X, Y, Z, 3)`` colours through 3-D shared encoders ->
    ``(B, num_tokens, latent / num_tokens)`` (semantics and colour take half each)."""

    def __init__(self, cfg: SceneEncoderConfig, latent: int, table: Tensor):
        super().__init__()
        self.cfg = cfg
        self.register_buffer("table", table, persistent=False)
        c_h = table.shape[1]
        c = cfg.reduced_dim if cfg.dim_reduction else c_h
        self.reduce = nn.Linear(c_h, cfg.reduced_dim) if cfg.dim_reduction else nn.Identity()
        self.semantic = SharedEncoder(c, cfg.growth * cfg.reduced_dim, ndim=3)  # final width as the 2-D block
        self.color = SharedEncoder(3, cfg.growth * 3, ndim=3)
        self.semantic_map = zero_module(nn.Linear(cfg.growth * cfg.reduced_dim, latent // 2))
        self.color_map = zero_module(nn.Linear(cfg.growth * 3, latent // 2))

    def forward(self, label: Tensor, rgb: Tensor) -> Tensor:
        b = label.shape[0]
        reduced = self.reduce(self.table)
        sem = reduced.index_select(0, label.reshape(-1)).view(*label.shape, -1).permute(0, 4, 1, 2, 3)
        col = rgb.float().permute(0, 4, 1, 2, 3) / self.cfg.color_scale
        n = self.cfg.num_tokens
        s = self.semantic_map(self.semantic(sem)).reshape(b, n, -1)
        c = self.color_map(self.color(col)).reshape(b, n, -1)
        return torch.cat([s, c], dim=-1)


def _plane_inputs(grid: SensorGridConfig) -> dict[str, Tensor]:
    x, y, z = grid.shape
    out = {}
    for p in MODEL_PLANES:
        hw = (y, x) if p == "down" else (z, y if p.endswith("_x") else x)
        out[f"{p}_depth"] = torch.empty(1, *hw)
        out[f"{p}_rgb"] = torch.empty(1, *hw, 3, dtype=torch.uint8)
        out[f"{p}_label"] = torch.zeros(1, *hw, dtype=torch.int64)
    return out


def _count(fn) -> float:
    counter = FlopCounterMode(display=False)
    with counter:
        fn()
    return counter.get_total_flops() / 2 / 1e9  # multiply-adds, in G


def scene_comprehension_cost(latent: int = 256, table_dim: int = 512, num_classes: int = 137, frames: int = NUM_FRAMES,
                             grid: SensorGridConfig = DEFAULT_GRID, scene_cfg: SceneEncoderConfig = SceneEncoderConfig()) -> dict[str, float]:
    """GFLOPs (multiply-adds / 1e9) per sample of each variant (:data:`VARIANTS`), scene
    encoder plus the scene cross-attention of ``frames`` queries of width ``latent``."""
    out = {}
    with torch.device("meta"):
        table = torch.empty(num_classes, table_dim)
        attention = cross_attention(latent, scene_cfg.num_tokens, DenoiserConfig(latent=latent))
        query = torch.empty(1, frames, latent)
        planes = _plane_inputs(grid)
        volume = (torch.zeros(1, *grid.shape, dtype=torch.int64), torch.empty(1, *grid.shape, 3, dtype=torch.uint8))
        for variant in VARIANTS:
            cfg = SceneEncoderConfig(**{**scene_cfg.__dict__, "dim_reduction": variant in ("dimred_only", "both")})
            if variant in ("bt_only", "both"):
                enc = SceneEncoder(cfg, latent, table)
                run = lambda enc=enc: attention(query, t := enc(planes), t, need_weights=False)  # noqa: E731
            else:
                enc = VolumeSceneEncoder(cfg, latent, table)
                run = lambda enc=enc: attention(query, t := enc(*volume), t, need_weights=False)  # noqa: E731
            with torch.no_grad():
                out[variant] = _count(run)
    return out


def cost_table(configs: Mapping[str, dict] | None = None) -> str:
    """The paper's cost table with ours beside it, as text.

    ``configs``: column name -> keyword arguments of :func:`scene_comprehension_cost`
    (default: the paper's setting, and our two presets with the shipped MiniLM table).
    """
    if configs is None:
        configs = {
            "ours, paper setting (L 256, C_h 512)": dict(latent=256, table_dim=512),
            "ours, paper preset (L 512, MiniLM 384)": dict(latent=512, table_dim=384),
            "ours, small preset (L 256, MiniLM 384)": dict(latent=256, table_dim=384),
        }
    cols = {name: scene_comprehension_cost(**kw) for name, kw in configs.items()}
    head = ["variant", "paper"] + list(cols)
    rows = [[LABELS[v], f"{PAPER_GFLOPS[v]:.2f}"] + [f"{c[v]:.2f}" for c in cols.values()] for v in VARIANTS]
    widths = [max(len(r[i]) for r in [head] + rows) for i in range(len(head))]
    fmt = lambda r: "  ".join(s.rjust(w) if i else s.ljust(w) for i, (s, w) in enumerate(zip(r, widths)))  # noqa: E731
    lines = ["Scene comprehension cost, GFLOPs per sample (1 multiply-add = 1 FLOP, as the paper)", fmt(head), fmt(["-" * w for w in widths])]
    return "\n".join(lines + [fmt(r) for r in rows])


if __name__ == "__main__":
    print(cost_table())
