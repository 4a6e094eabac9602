"""``ssomotion export``: a motion out to the field's tools.

    ssomotion export MOTION.npz -o OUT.npz|OUT.bvh [--up z|y] [--body-model PATH] [--gender G]

MOTION.npz is any motion file ssomotion writes or wrote (:mod:`ssomotion.body.motion_file`:
``synthesize`` output, a saved :class:`~ssomotion.body.motion.Motion`, older files too).
``OUT.npz`` is an AMASS-style SMPL-X file (:mod:`ssomotion.export.amass`), ``OUT.bvh`` a BVH
of the 22-joint body skeleton (:mod:`ssomotion.export.bvh`); ``--up y`` writes the BVH Y up,
for Blender's default importer.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

log = logging.getLogger(__name__)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export", help="export a motion to AMASS-style SMPL-X .npz or BVH",
                       description="Write MOTION (a motion .npz from ssomotion) as an AMASS-style SMPL-X .npz or a "
                                   "BVH file, by the suffix of -o. Z up and metres unless --up y (BVH only).")
    p.add_argument("motion", metavar="MOTION.npz", type=Path, help="motion file (synthesize output or a saved Motion)")
    p.add_argument("-o", "--out", type=Path, required=True, metavar="OUT.npz|OUT.bvh",
                   help="output: .npz = AMASS-style SMPL-X, .bvh = BVH (written atomically)")
    p.add_argument("--up", choices=("z", "y"), default="z",
                   help="up axis of the BVH (default z, the project's world; y for Blender's default BVH importer)")
    p.add_argument("--body-model", "--smplx-dir", dest="body_model", metavar="PATH",
                   help="SMPL-X folder or .npz whose skeleton the BVH uses and whose gender the .npz names "
                        "(default: $SSOMOTION_SMPLX_DIR, else the built-in mannequin)")
    p.add_argument("--gender", default="neutral", choices=("neutral", "male", "female"))
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ssomotion.errors import ValueRangeError
    from ssomotion.export import export_format

    fmt = export_format(args.out, args.up)  # before anything heavy loads
    if args.out.exists() and args.motion.exists() and args.out.resolve() == args.motion.resolve():
        raise ValueRangeError(f"{args.out}: the output would overwrite the input motion; give another -o")

    from ssomotion.body.model import BodyModel
    from ssomotion.body.motion_file import read_motion_file
    from ssomotion.export import export_motion

    file = read_motion_file(args.motion)
    motion = file.motion
    body = BodyModel(args.body_model, gender=args.gender)
    recorded = file.value("body_model")  # what a synthesis output records
    if recorded and recorded != body.describe():
        log.warning("%s was made with body model %r; exporting with %r (choose with --body-model)", args.motion, recorded, body.describe())
    out = export_motion(motion, args.out, body, up=args.up)
    what = "AMASS-style SMPL-X .npz (Z up)" if fmt == "amass" else f"BVH ({args.up.upper()} up, metres)"
    print(f"wrote {out}: {what}, {len(motion)} frames at {motion.fps:g} fps, body {body.describe()}")
    return 0
