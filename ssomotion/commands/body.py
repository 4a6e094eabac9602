"""``ssomotion body``: which body model is in use, and pictures of it.

    ssomotion body info [--smplx-dir DIR] [--gender G]
    ssomotion body render -o PNG [--pose rest,sit] [--smplx-dir DIR]
    ssomotion body mannequin -o FILE.npz [--height M] [--girth X]
"""

from __future__ import annotations

import argparse
import logging

from ssomotion.errors import ValueRangeError

log = logging.getLogger(__name__)


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("body", help="body model: info, render, mannequin", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="body_command", metavar="ACTION", required=True)

    def model_args(p: argparse.ArgumentParser) -> None:
        p.add_argument("--smplx-dir", default=None, help="folder with SMPLX_{NEUTRAL,MALE,FEMALE}.npz (default: $SSOMOTION_SMPLX_DIR, else the built-in mannequin)")
        p.add_argument("--gender", default="neutral", choices=("neutral", "male", "female"))

    info = sub.add_parser("info", help="print the model in use, vertex/joint counts, height")
    model_args(info)
    info.set_defaults(func=run_info)

    render = sub.add_parser("render", help="render the body off-screen to a PNG")
    model_args(render)
    render.add_argument("-o", "--output", required=True, help="PNG to write")
    render.add_argument("--pose", default="rest", help="pose name(s), comma-separated: rest, stand, sit, walk, lie")
    render.add_argument("--size", default="480x720", help="size of each panel, WIDTHxHEIGHT pixels")
    render.set_defaults(func=run_render)

    mannequin = sub.add_parser("mannequin", help="write a mannequin as a SMPL-X-format .npz (not SMPL-X)")
    mannequin.add_argument("-o", "--output", required=True, help=".npz to write (name it SMPLX_NEUTRAL.npz to use it as a model folder)")
    mannequin.add_argument("--height", type=float, default=1.70, help="standing height, metres")
    mannequin.add_argument("--girth", type=float, default=1.0, help="limb and trunk thickness scale")
    mannequin.set_defaults(func=run_mannequin)


def _model(args):
    from ssomotion.body.model import BodyModel

    return BodyModel(args.smplx_dir, gender=args.gender)


def run_info(args) -> int:
    import torch

    from ssomotion.body import skeleton as sk

    model = _model(args)
    with torch.no_grad():
        rest_pelvis = model.rest_pelvis().cpu().numpy()
        low = float(model.rest_vertices()[:, 1].min())
    print(f"model:        {model.describe()}")
    print(f"file:         {model.path}")
    print(f"vertices:     {model.num_vertices}")
    print(f"faces:        {len(model.faces)}")
    print(f"joints:       {sk.NUM_JOINTS} ({sk.NUM_BODY_JOINTS} driven by the 69-number motion vector)")
    print(f"betas:        {model.num_betas}")
    print(f"height:       {model.rest_height():.3f} m (rest pose, crown to soles)")
    print(f"pelvis:       {rest_pelvis[1] - low:.3f} m above the soles")
    print(f"pose blends:  {'yes' if model.has_posedirs else 'none (posedirs are zero)'}")
    return 0


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ValueRangeError(f"--size must be WIDTHxHEIGHT, got {text!r}") from None
    if not (64 <= w <= 4096 and 64 <= h <= 4096):
        raise ValueRangeError(f"--size must be between 64 and 4096 pixels per side, got {text!r}")
    return w, h


def run_render(args) -> int:
    from ssomotion.body.poses import POSE_NAMES
    from ssomotion.body.render import render_poses

    poses = [p.strip() for p in args.pose.split(",") if p.strip()]
    unknown = [p for p in poses if p not in POSE_NAMES]
    if not poses or unknown:
        raise ValueRangeError(f"--pose must name poses from {', '.join(POSE_NAMES)}, got {args.pose!r}")
    size = _size(args.size)
    model = _model(args)
    path = render_poses(model, poses, args.output, size)
    log.info("wrote %s (%s)", path, model.describe())
    return 0


def run_mannequin(args) -> int:
    from ssomotion.body.mannequin import MannequinSpec, write_mannequin

    if not 1.0 <= args.height <= 2.3:
        raise ValueRangeError(f"--height must be between 1.0 and 2.3 m, got {args.height}")
    if not 0.6 <= args.girth <= 1.6:
        raise ValueRangeError(f"--girth must be between 0.6 and 1.6, got {args.girth}")
    path = write_mannequin(args.output, MannequinSpec(height=args.height, girth=args.girth))
    log.info("wrote %s (ssomotion mannequin, not SMPL-X)", path)
    return 0
