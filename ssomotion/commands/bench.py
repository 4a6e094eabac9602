"""``ssomotion bench``: speed benchmarks that print side-by-side ratios measured in one run."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ssomotion.conventions import DEFAULT_STEPS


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
    m.add_argument("--steps", type=int, default=DEFAULT_STEPS, help="denoising steps for the sampling timing")
    m.add_argument("--repeats", type=int, default=2)
    m.add_argument("--cost-only", action="store_true", help="only the analytic cost table")
    m.set_defaults(func=run_model)
    y = bs.add_parser("synthesis", help="one 30-frame round at 1000 / 50 / 20 steps; real-time factor of a rollout")
    y.add_argument("--checkpoint", type=Path, help="control checkpoint (default: the shipped one)")
    y.add_argument("--repeats", type=int, default=3)
    y.add_argument("--long-steps", type=int, default=1000, help="the long run's steps (official sampler: 1000)")
    y.add_argument("--threads", type=int, default=None,
                   help="torch intra-op threads (default: torch's, one per core, as `ssomotion synthesize` runs)")
    y.add_argument("--json", action="store_true", help="print only the JSON line")
    y.set_defaults(func=run_synthesis)
    s = bs.add_parser("startup", help="import time of `synthesize` before its first round next to torch's bare import")
    s.add_argument("--repeats", type=int, default=5, help="fresh interpreters per side, alternating (median; default 5)")
    s.add_argument("--json", action="store_true", help="print only the JSON line")
    s.set_defaults(func=run_startup)
    v = bs.add_parser("viewer", help="the viewer window at 1280x800 on the demo room: playback fps, map-panel refresh ms")
    v.add_argument("--frames", type=int, default=150, help="played frames timed (default 150)")
    v.add_argument("--panel-repeats", type=int, default=30, help="map-panel refreshes timed (median)")
    v.add_argument("--size", default="1280x800", metavar="WxH", help="window size (default 1280x800)")
    v.add_argument("--json", action="store_true", help="print only the JSON line")
    v.set_defaults(func=run_viewer)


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

    import torch

    if args.threads is not None:
        torch.set_num_threads(max(1, args.threads))
    res = run_synthesis_bench(args.checkpoint, args.repeats, args.long_steps)
    res["threads"] = torch.get_num_threads()
    if not args.json:
        for k in (f"round_ms_{args.long_steps}", "round_ms_50", "round_ms_20"):
            print(f"  {k:22s} {res[k]:10.1f} ms  (guided via {res['guidance_via']} at every step, one 30-frame round incl. maps and planning)")
        print(f"  {'round_ms_50_via_model':22s} {res['round_ms_50_via_model']:10.1f} ms  (the official guidance: an extra denoiser pass per step)")
        print(f"  {'round_ms_50_unguided':22s} {res['round_ms_50_unguided']:10.1f} ms  (target: round_ms_50 <= 1000)")
        print(f"  {'round_ms_50_walk':22s} {res['round_ms_50_walk']:10.1f} ms  (the default walk round: final guidance iterations only)")
        print(f"  rollout \"walk to the sofa, then sit on it\": {res['rollout_motion_s']} s of motion in "
              f"{res['rollout_wall_s']} s -> rtf_50 = {res['rtf_50']}  (target >= 1.0)")
    print(json.dumps(res))
    return 0


def run_viewer(args: argparse.Namespace) -> int:
    from ssomotion.errors import ValueRangeError

    if args.frames < 1 or args.panel_repeats < 1:
        raise ValueRangeError(f"--frames and --panel-repeats must be >= 1, got {args.frames} and {args.panel_repeats}")
    try:
        w, h = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        raise ValueRangeError(f"--size: expected WIDTHxHEIGHT like 1280x800, got {args.size!r}") from None
    if not (640 <= w <= 8192 and 480 <= h <= 8192):
        raise ValueRangeError(f"--size: {w}x{h} is outside 640x480 .. 8192x8192")
    from viewer.bench import ViewerBenchConfig, run_viewer_bench

    res = run_viewer_bench(ViewerBenchConfig(frames=args.frames, size=(w, h), panel_repeats=args.panel_repeats),
                           progress=not args.json)
    if not args.json:
        t = res["targets"]
        print(f"viewer window {res['resolution'][0]}x{res['resolution'][1]} (3D view {res['view_pixels'][0]}x"
              f"{res['view_pixels'][1]}), {res['scene']}, {res['gl']}")
        print(f"  playback   {res['fps']:8.1f} fps  ({res['frame_ms']:.1f} ms / frame median, "
              f"{res['frames']} frames)   target >= {t['fps']:g}")
        print("    per frame: " + ", ".join(f"{k} {v:.1f} ms" for k, v in res["stages_ms"].items() if k != "total"))
        print(f"  map panels {res['panels_ms']:8.2f} ms  (six maps computed and shown, median)   target <= {t['panels_ms']:g}")
    print(json.dumps(res))
    return 0


def run_startup(args: argparse.Namespace) -> int:
    from ssomotion.errors import ValueRangeError

    if args.repeats < 1:
        raise ValueRangeError(f"--repeats must be >= 1, got {args.repeats}")
    from ssomotion.bench.startup import StartupBenchConfig, run_startup_bench

    res = run_startup_bench(StartupBenchConfig(repeats=args.repeats), progress=not args.json)
    if not args.json:
        print(f"  import torch (bare)            {res['torch_import_s']:6.2f} s  (median of {res['repeats']} fresh interpreters)")
        print(f"  synthesize, to its first round {res['synthesize_imports_s']:6.2f} s  ({res['modules']} modules, "
              f"{res['packages']} packages; torch._dynamo {'loaded' if res['torch_dynamo'] else 'not loaded'})")
        print(f"  difference of the medians {res['difference_of_medians_s']:+.2f} s, ratio {res['ratio']:.2f} x")
        print(f"  extra beyond torch in the same interpreter {res['extra_s']:+.2f} s (median)   target: <= "
              f"{res['target_extra_s']:g} s -> {'met' if res['met'] else 'NOT met'}")
        print("  heaviest beyond torch (-X importtime, own time of each package's modules): "
              + ", ".join(f"{k} {v:.2f} s" for k, v in res["heaviest_beyond_torch_s"].items()))
    print(json.dumps(res))
    return 0
