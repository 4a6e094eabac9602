"""``ssomotion bench``: speed benchmarks that print side-by-side ratios measured in one run."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="speed benchmarks (ratios measured side by side)")
    bs = p.add_subparsers(dest="bench", metavar="BENCH", required=True)
    t = bs.add_parser("triplane", help="fast tri-plane maps vs the dense reference; voxelising 1M triangles")
    t.add_argument("--poses", type=int, default=20, help="body poses in the demo room (default 20)")
    t.add_argument("--repeats", type=int, default=5, help="fast-path timings per pose (median)")
    t.add_argument("--mesh-faces", type=int, default=1_000_000, help="triangles of the voxelisation mesh")
    t.add_argument("--json", action="store_true", help="print only the JSON line")
    t.set_defaults(func=run_triplane)
    m = bs.add_parser("model", help="scene-comprehension cost (GFLOPs, ours next to the paper's) and model speed")
    m.add_argument("--batch-size", type=int, default=64)
    m.add_argument("--steps", type=int, default=50, help="denoising steps for the sampling timing")
    m.add_argument("--repeats", type=int, default=2)
    m.add_argument("--cost-only", action="store_true", help="only the analytic cost table")
    m.set_defaults(func=run_model)
    y = bs.add_parser("synthesis", help="one 30-frame round at 1000 / 50 / 20 steps; real-time factor of a rollout")
    y.add_argument("--checkpoint", type=Path, help="control checkpoint (default: the shipped one)")
    y.add_argument("--repeats", type=int, default=3)
    y.add_argument("--long-steps", type=int, default=1000, help="the long run's steps (official sampler: 1000)")
    y.add_argument("--json", action="store_true", help="print only the JSON line")
    y.set_defaults(func=run_synthesis)


def run_triplane(args: argparse.Namespace) -> int:
    from ssomotion.bench.triplane import TriplaneBenchConfig, run_triplane_bench

    cfg = TriplaneBenchConfig(poses=args.poses, repeats=args.repeats, mesh_faces=args.mesh_faces)
    res = run_triplane_bench(cfg, progress=not args.json)
    if not args.json:
        print(f"demo room: {res['voxels']} voxels, {res['poses']} poses")
        print(f"  fast  {res['fast_ms']:8.3f} ms / frame (median)   target <= 5")
        print(f"  dense {res['dense_ms']:8.2f} ms / frame (median)")
        print(f"  ratio {res['ratio']:8.1f} x                     target >= 100   identical: {res['identical']}")
        print(f"  official-style (torch grid_sample) {res['official_style_ms']:8.2f} ms / frame: "
              f"{res['ratio_official_style']:.1f} x slower than fast; label agreement {res['official_style_label_agreement']:.4f}")
        print(f"  voxelise {res['voxelize_faces']} triangles: {res['voxelize_s']:.2f} s   target <= 3")
    print(json.dumps(res))
    return 0


def run_model(args: argparse.Namespace) -> int:
    from ssomotion.model.cost import cost_table

    print(cost_table())
    if not args.cost_only:
        from ssomotion.train.speed import speed_report

        print(speed_report(batch_size=args.batch_size, steps=args.steps, repeats=args.repeats))
    return 0


def run_synthesis(args: argparse.Namespace) -> int:
    from ssomotion.bench.synthesis import run_synthesis_bench

    res = run_synthesis_bench(args.checkpoint, args.repeats, args.long_steps)
    if not args.json:
        for k in (f"round_ms_{args.long_steps}", "round_ms_50", "round_ms_20"):
            print(f"  {k:16s} {res[k]:10.1f} ms  (guided, one 30-frame round incl. maps and planning)")
        print(f"  rollout \"walk to the sofa, then sit on it\": {res['rollout_motion_s']} s of motion in "
              f"{res['rollout_wall_s']} s -> rtf_50 = {res['rtf_50']}  (target >= 1.0)")
    print(json.dumps(res))
    return 0
