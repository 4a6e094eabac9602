"""``ssomotion synthesize``: an instruction in a scene -> a long, scene-aware motion."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("synthesize", help="synthesise a motion for an instruction in a scene",
                       description="Plan INSTRUCTION in SCENE (default: the demo room) and roll it out round by round "
                                   "with the diffusion model; writes a motion .npz (and optionally an mp4).")
    p.add_argument("instruction", help='e.g. "walk to the sofa, then sit on it" or "walk to 2.0 1.5"')
    p.add_argument("--scene", type=Path, help="scene file or SSO (default: the built-in demo room)")
    p.add_argument("--format", default="auto")
    p.add_argument("--start", nargs=3, type=float, metavar=("X", "Y", "HEADING"),
                   help="start position (m) and heading (degrees; 0 faces +y, counter-clockwise)")
    p.add_argument("--checkpoint", type=Path, help="control checkpoint (default: the shipped small model)")
    p.add_argument("--smplx-dir", help="licensed SMPL-X folder (default: the built-in mannequin)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--samples", type=int, default=1, help="parallel samples (best-of-k evaluation)")
    p.add_argument("--steps", type=int, default=50, help="denoising steps per round")
    p.add_argument("--no-guidance", action="store_true", help="switch scene guidance off")
    p.add_argument("-o", "--out", type=Path, default=Path("motion.npz"))
    p.add_argument("--mp4", type=Path, help="also render an mp4 (scene + body, camera following the body)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tqdm.auto import tqdm

    from ssomotion.errors import ValueRangeError
    from ssomotion.synthesis.api import Synthesizer, check_instruction, save_motion
    from ssomotion.synthesis.rollout import DenoiseStepEvent, Finished, RolloutConfig, RoundDone, TaskSwitched

    text = check_instruction(args.instruction)
    if args.samples < 1 or args.steps < 1:
        raise ValueRangeError("--samples and --steps must be >= 1")
    synth = Synthesizer(args.checkpoint, args.smplx_dir)
    print(f"model: {synth.describe()}")
    ctx = synth.prepare(args.scene, args.format)
    cfg = RolloutConfig(steps=args.steps, guidance=not args.no_guidance, num_samples=args.samples, seed=args.seed)
    rollout, plan = synth.rollout(ctx, text, args.start, cfg)
    for i, t in enumerate(plan):
        print(f"task {i}: {t.action:8s} -> ({t.goal_xy[0]:.2f}, {t.goal_xy[1]:.2f})  ~{t.duration:.1f} s")
    result = None
    with tqdm(desc="denoising", unit="step") as bar:
        for ev in rollout:
            if isinstance(ev, DenoiseStepEvent):
                bar.update(1)
            elif isinstance(ev, RoundDone):
                bar.set_postfix(round=ev.round, frames=ev.params.shape[1])
            elif isinstance(ev, TaskSwitched) and ev.reason == "timeout":
                tqdm.write(f"task {ev.task_index} ({plan[ev.task_index].action}) timed out: goal not reached within its round cap")
            elif isinstance(ev, Finished):
                result = ev.result
    out = save_motion(args.out, result, synth.body, instruction=text, scene=ctx.name, seed=args.seed,
                      checkpoint=synth.checkpoint)
    print(f"wrote {out} ({result.params.shape[1]} frames, {result.params.shape[1] / result.fps:.1f} s, {result.rounds} rounds)")
    if args.mp4:
        from ssomotion.synthesis.video import render_motion_video

        print(f"wrote {render_motion_video(ctx, result.params[0], synth.body, args.mp4)}")
    return 0
