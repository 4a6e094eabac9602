"""``ssomotion synthesize``: an instruction in a scene -> a long, scene-aware motion.

    ssomotion synthesize [SCENE] --instruction "..." [--start X Y] [--heading DEG] [--seed N]
                         [--steps 50] [--samples K] [--checkpoint C] [--body-model PATH]
                         -o motion.npz [--video out.mp4]

Without SCENE the built-in demo room is used. The older form ``ssomotion synthesize
INSTRUCTION [--scene S] [--start X Y HEADING] [--smplx-dir D] [--mp4 F]`` still works.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from ssomotion.conventions import DEFAULT_STEPS

USAGE = ('ssomotion synthesize [SCENE] --instruction "..." [--start X Y] [--heading DEG] [--seed N] [--steps 50] '
         '[--samples K] [--checkpoint C] [--body-model PATH] -o motion.npz [--video out.mp4]')


class _Formatter(argparse.HelpFormatter):
    def _format_args(self, action: argparse.Action, default_metavar: str) -> str:
        if action.dest == "start":
            return "X Y"
        return super()._format_args(action, default_metavar)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("synthesize", help="synthesise a motion for an instruction in a scene", usage=USAGE,
                       formatter_class=_Formatter,
                       description="Plan the instruction in SCENE (default: the built-in demo room) and roll it out "
                                   "round by round with the diffusion model; writes a motion .npz (and optionally an mp4).")
    p.add_argument("scene", nargs="?", metavar="SCENE", help="scene file or SSO (default: the built-in demo room)")
    p.add_argument("-i", "--instruction", help='e.g. "walk to the sofa, then sit on it" or "walk to 2.0 1.5"')
    p.add_argument("--scene", dest="scene_opt", metavar="SCENE", help=argparse.SUPPRESS)  # old form
    p.add_argument("--format", default="auto", help="scene file format (default: from the file name)")
    p.add_argument("--start", nargs="+", metavar="X_Y",
                   help="start position of the pelvis on the floor, metres (default: the demo stand pose in the "
                        "demo room, else the free spot nearest the scene centre); a spot inside furniture is moved "
                        "to the nearest free one")
    p.add_argument("--heading", type=float, metavar="DEG",
                   help="start heading, degrees: 0 faces world +y, counter-clockwise positive (default 0, or the "
                        "demo stand pose's)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--steps", type=int, default=DEFAULT_STEPS, help=f"denoising steps per round (default {DEFAULT_STEPS})")
    p.add_argument("--samples", type=int, default=1, help="parallel samples (best-of-k evaluation); sample 0 is saved as "
                                                          "params, all of them as samples")
    p.add_argument("--checkpoint", type=Path, help="control checkpoint (default: the shipped small model)")
    p.add_argument("--body-model", "--smplx-dir", dest="body_model", metavar="PATH",
                   help="licensed SMPL-X folder or .npz (default: the checkpoint's body, the built-in mannequin)")
    p.add_argument("--no-guidance", action="store_true", help="switch scene guidance off")
    p.add_argument("--no-foot-lock", action="store_true",
                   help="keep the model's feet as sampled (default: plant the stance feet, leg angles only)")
    p.add_argument("--no-refine", action="store_true",
                   help="keep the sit / lie frames as rolled out (default: refine them as a whole through forward "
                        "kinematics against the furniture, the floor, jumps and the target pose)")
    p.add_argument("--no-smooth", action="store_true",
                   help="keep the pelvis path as rolled out (default: take the acceleration spikes of round starts "
                        "out of it, translation only)")
    p.add_argument("--no-despike", action="store_true",
                   help="keep frames where a foot jumps (default: rebuild them from their neighbours)")
    p.add_argument("--no-land", action="store_true",
                   help="do not bend a sit / lie round onto its target pose, nor turn a walk to its approach heading")
    p.add_argument("-o", "--out", type=Path, default=Path("motion.npz"), help="motion .npz (default: motion.npz)")
    p.add_argument("--video", "--mp4", dest="video", type=Path, metavar="OUT.mp4",
                   help="also render an mp4 (scene + body, camera following the body)")
    p.set_defaults(func=run)


def resolve_inputs(args: argparse.Namespace) -> tuple[str, str | None, tuple[float, float] | None, float | None]:
    """``(instruction, scene, start_xy, heading)`` from the new form or the old one.

    Old form: the positional is the instruction (when ``--instruction`` is not given and it
    is no file: it has a space, or ``--scene`` is given), ``--start X Y HEADING``.
    """
    from ssomotion.errors import ValueRangeError

    scene, text = args.scene, args.instruction
    if text is None and scene is not None and (args.scene_opt is not None
                                               or (not Path(scene).exists() and any(c.isspace() for c in scene))):
        text, scene = scene, None
    if args.scene_opt is not None:
        if scene is not None:
            raise ValueRangeError(f"two scenes given ({scene!r} and --scene {args.scene_opt!r}); give SCENE once")
        scene = args.scene_opt
    if text is None:
        raise ValueRangeError('no instruction; give one with --instruction, e.g. --instruction "walk to the sofa, then sit on it"')
    start, heading = None, args.heading
    if args.start is not None:
        try:
            values = [float(v) for v in args.start]
        except ValueError:
            values = []
        if len(values) not in (2, 3) or not all(math.isfinite(v) for v in values):
            raise ValueRangeError(f"--start {' '.join(args.start)}: expected X Y, two finite numbers in metres "
                                  "(give the heading with --heading DEG; put SCENE before the options)")
        start = (values[0], values[1])
        if len(values) == 3:  # old form: --start X Y HEADING
            if heading is not None:
                raise ValueRangeError("heading given twice (--start X Y HEADING and --heading); use --start X Y --heading DEG")
            heading = values[2]
    if heading is not None and not math.isfinite(heading):
        raise ValueRangeError(f"--heading {heading}: expected a finite angle in degrees")
    return text, scene, start, heading


def check_inputs(args: argparse.Namespace) -> tuple[str, str | None, tuple[float, float] | None, float | None]:
    """:func:`resolve_inputs`, then every check that needs no model, before torch loads: the
    instruction's wording, the counts, that the named files exist and, in the demo room,
    that the objects the instruction names are there (other scenes are checked once loaded).

    Raises:
        SSOMotionError: the first problem, as one line.
    """
    from ssomotion.errors import InputFileError, ValueRangeError
    from ssomotion.synthesis.instructions import parse_clauses

    text, scene, start_xy, heading = resolve_inputs(args)
    text = text.strip()
    if args.samples < 1 or args.steps < 1:
        raise ValueRangeError(f"--samples {args.samples} / --steps {args.steps}: both must be >= 1")
    clauses = parse_clauses(text)  # the wording
    for path, what in ((scene, "no such file"), (args.checkpoint, "no such checkpoint"),
                       (args.body_model, "no such file or folder")):
        if path is not None and not Path(path).exists():
            raise InputFileError(Path(path), what)
    if scene is None and any(c.query is not None for c in clauses):
        from ssomotion.scene.rooms import demo_room
        from ssomotion.synthesis.instructions import parse_instructions

        parse_instructions(text, demo_room())  # the named objects (0.3 s to build the room again later)
    return text, scene, start_xy, heading


@dataclass
class Started:
    """What :func:`start` prepared: the model, the scene, the planned rollout (not yet run)."""

    text: str
    synth: Any
    ctx: Any
    config: Any
    rollout: Any
    plan: list


def start(args: argparse.Namespace, echo: Callable[[str], None] = print) -> Started:
    """Everything ``synthesize`` does before its first round: the input checks, then the
    model, the scene and the plan (``ssomotion bench startup`` records the imports up to
    here). ``echo`` receives the model and plan lines."""
    text, scene, start_xy, heading = check_inputs(args)

    from ssomotion.synthesis.api import Synthesizer, default_start
    from ssomotion.synthesis.rollout import RolloutConfig

    synth = Synthesizer(args.checkpoint, args.body_model)
    echo(f"model: {synth.describe()}")
    ctx = synth.prepare(scene, args.format)
    pose = None
    if start_xy is not None or heading is not None:
        x, y, h = default_start(ctx)
        if start_xy is not None:
            (x, y), h = start_xy, 0.0
        pose = (x, y, heading if heading is not None else h)
    cfg = RolloutConfig(steps=args.steps, guidance=not args.no_guidance, foot_lock=not args.no_foot_lock,
                        refine=not args.no_refine, land=not args.no_land, smooth_path=not args.no_smooth,
                        despike=not args.no_despike,
                        num_samples=args.samples, seed=args.seed)
    rollout, plan = synth.rollout(ctx, text, pose, cfg)
    for i, t in enumerate(plan):
        echo(f"task {i}: {t.action:8s} -> ({t.goal_xy[0]:.2f}, {t.goal_xy[1]:.2f})  ~{t.duration:.1f} s")
    return Started(text, synth, ctx, cfg, rollout, plan)


def run(args: argparse.Namespace) -> int:
    s = start(args)
    from ssomotion.synthesis.api import run_rollout, save_motion

    text, synth, ctx, cfg, rollout = s.text, s.synth, s.ctx, s.config, s.rollout
    result = run_rollout(rollout)
    out = save_motion(args.out, result, synth.body, instruction=text, scene=ctx.name, seed=args.seed,
                      checkpoint=synth.checkpoint, config=cfg)
    frames = int(result.lengths[0])  # sample 0's, the one written as params
    rounds = (frames - cfg.history) // (cfg.round_frames - cfg.history)
    print(f"wrote {out} ({frames} frames, {frames / result.fps:.1f} s, {rounds} rounds)")
    if args.video:
        from ssomotion.synthesis.video import render_motion_video

        print(f"wrote {render_motion_video(ctx, result.sample(0), synth.body, args.video)}")
    return 0
