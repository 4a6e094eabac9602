"""``ssomotion cost``: the paper's scene-comprehension cost ablation, measured."""

from __future__ import annotations

import argparse
import json

#: JSON keys of the four variants, in the issue's naming.
JSON_KEYS = {"neither": "neither", "bt_only": "triplane_only", "dimred_only": "reduction_only", "both": "both"}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("cost", help="GFLOPs per sample of scene comprehension (4 variants) next to the paper's",
                       description="Measure with torch's FlopCounterMode the scene comprehension + motion-scene "
                                   "correlation cost of one sample with / without tri-plane decomposition and "
                                   "dimensionality reduction, and print it beside the paper's numbers.")
    p.add_argument("--preset", choices=("paper", "small"), default="paper")
    p.add_argument("--table-dim", type=int, default=None,
                   help="C_h of the label table (default: the paper's CLIP 512; the shipped MiniLM table is 384)")
    p.add_argument("--json", action="store_true", help="end with one JSON line")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import torch

    from ssomotion.model.config import ModelConfig
    from ssomotion.model.cost import LABELS, PAPER_GFLOPS, VARIANTS, scene_comprehension_cost
    from ssomotion.model.denoiser import SSOMotionModel
    from ssomotion.semantics.table import default_table

    latent = ModelConfig.from_preset(args.preset).denoiser.latent
    table_dim = args.table_dim or 512
    ours = scene_comprehension_cost(latent=latent, table_dim=table_dim)
    print(f"scene comprehension cost, GFLOPs / sample ({args.preset} preset: latent {latent}, C_h {table_dim}; "
          f"1 multiply-add = 1 FLOP as the paper)")
    print(f"{'variant':24s} {'paper':>10s} {'ours':>10s} {'ours/paper':>10s}")
    for v in VARIANTS:
        print(f"{LABELS[v]:24s} {PAPER_GFLOPS[v]:10.2f} {ours[v]:10.2f} {ours[v] / PAPER_GFLOPS[v]:10.2f}")
    table = default_table()
    cfg = ModelConfig.from_preset(args.preset, control=True, table_dim=table.dim, num_classes=len(table))
    model = SSOMotionModel(cfg, torch.as_tensor(table.embeddings.copy()))
    params = {name: sum(p.numel() for p in mod.parameters()) for name, mod in model.control.named_children()}
    params["base"] = sum(p.numel() for p in model.base.parameters())
    params["total"] = sum(p.numel() for p in model.parameters())
    print("parameters: " + ", ".join(f"{k} {v / 1e6:.2f} M" for k, v in params.items()))
    if args.json:
        print(json.dumps({**{JSON_KEYS[v]: round(ours[v], 4) for v in VARIANTS}, "params": params}))
    return 0
