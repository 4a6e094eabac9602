"""``ssomotion demo``: the main job on the built-in demo room.

1. Generates the demo room, voxelises it (4 cm SSO) and writes the six tri-plane maps of a
   standing pose next to a chair as a PNG contact sheet.
2. With the shipped checkpoint, synthesises "walk to the sofa, then sit on it" (motion
   ``.npz`` and an off-screen mp4).
3. Opens the viewer on the result when there is a display; without one it says so and
   renders the viewer window off-screen to a PNG instead.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from ssomotion.conventions import DEFAULT_STEPS

DEMO_INSTRUCTION = "walk to the sofa, then sit on it"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="run the pipeline on the built-in demo room (and open the viewer)")
    p.add_argument("--out", type=Path, default=Path("out/demo"), metavar="DIR")
    p.add_argument("--instruction", default=DEMO_INSTRUCTION)
    p.add_argument("--steps", type=int, default=DEFAULT_STEPS, help="denoising steps per round")
    p.add_argument("--no-synthesis", action="store_true", help="only the scene, SSO and maps")
    p.add_argument("--no-view", action="store_true", help="do not open or render the viewer")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    out: Path = args.out
    _maps(out)
    motion = None if args.no_synthesis else _synthesis(args, out)
    if args.no_view:
        return 0
    from ssomotion.synthesis.api import DEFAULT_CHECKPOINT
    from viewer.app import ViewOptions, run_view

    ckpt = DEFAULT_CHECKPOINT if DEFAULT_CHECKPOINT.is_file() else None
    if os.environ.get("DISPLAY") and not os.environ.get("SSOMOTION_HEADLESS"):
        print("opening the viewer (close the window to finish)")
        return run_view(ViewOptions(motion=motion, checkpoint=ckpt, instruction=args.instruction))
    shot = out / "viewer.png"
    print("no display: rendering the viewer window off-screen instead")
    rc = run_view(ViewOptions(motion=motion, checkpoint=ckpt, instruction=args.instruction, screenshot=shot))
    print(f"viewer     {shot}")
    return rc


def _maps(out: Path) -> None:
    import time

    from ssomotion.occupancy import BodyFrame, compute_triplanes, voxelize
    from ssomotion.occupancy.sheet import contact_sheet, save_maps_npz
    from ssomotion.scene import save_scene
    from ssomotion.scene.rooms import DEMO_STAND_POSE, demo_room

    t0 = time.perf_counter()
    room = demo_room()
    ply = save_scene(room, out / f"{room.name}.ply")
    print(f"scene      {ply}  ({len(room.faces)} triangles, {len(room.objects)} objects: "
          f"{', '.join(sorted({o.category for o in room.objects}))})")
    occ = voxelize(room)
    sso = occ.save(out / f"{room.name}_sso.npz")
    print(f"SSO        {sso}  ({len(occ)} voxels of {occ.voxel_size * 100:.0f} cm)")
    x, y, heading = DEMO_STAND_POSE
    maps = compute_triplanes(occ, BodyFrame.from_heading_deg([x, y, 0.93], heading))
    sheet = contact_sheet(maps, out / "triplane_sheet.png",
                          title=f"demo room: standing next to a chair at ({x:.2f}, {y:.2f}), heading {heading:.0f} deg")
    print(f"maps       {save_maps_npz(maps, out / 'triplane_maps.npz')}")
    print(f"contact sheet {sheet}  ({time.perf_counter() - t0:.1f} s)")


def _synthesis(args: argparse.Namespace, out: Path) -> Path | None:
    from ssomotion.synthesis import api
    from ssomotion.synthesis.rollout import RolloutConfig
    from ssomotion.synthesis.video import render_motion_video

    if not api.DEFAULT_CHECKPOINT.is_file():
        print(f"synthesis  skipped: no checkpoint at {api.DEFAULT_CHECKPOINT}")
        return None
    synth = api.Synthesizer()
    print(f"model      {synth.describe()}")
    ctx = synth.prepare(None)
    cfg = RolloutConfig(steps=args.steps)
    rollout, plan = synth.rollout(ctx, args.instruction, None, cfg)
    print(f"instruction \"{args.instruction}\": " + ", then ".join(t.action for t in plan), flush=True)
    result = api.run_rollout(rollout)
    motion = api.save_motion(out / "demo_motion.npz", result, synth.body, instruction=args.instruction, scene=ctx.name,
                             seed=cfg.seed, checkpoint=synth.checkpoint, config=cfg)
    print(f"motion     {motion}  ({result.params.shape[1] / result.fps:.1f} s, {result.rounds} rounds)")
    print(f"video      {render_motion_video(ctx, result.params[0], synth.body, out / 'demo_motion.mp4')}")
    return motion
