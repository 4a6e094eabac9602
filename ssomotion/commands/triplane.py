"""``ssomotion triplane``: the six tri-plane maps of a scene around one body frame."""

from __future__ import annotations

import argparse
from pathlib import Path

from ssomotion.formats import SCENE_FORMATS


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("triplane", help="render the six RGB-Depth-Semantic tri-plane maps around a pelvis",
                       description="Tri-plane maps of SSO_OR_SCENE (our .npz SSO, an official compact_occ.npy "
                                   "with its info JSON beside it, or any scene file, voxelised on the fly).")
    p.add_argument("source", metavar="SSO_OR_SCENE", type=Path)
    p.add_argument("--pelvis", nargs=3, type=float, required=True, metavar=("X", "Y", "Z"), help="world position, metres")
    p.add_argument("--heading", type=float, default=0.0, metavar="DEG",
                   help="yaw of the body's forward axis in degrees; 0 faces world +y, counter-clockwise positive (90 faces -x)")
    p.add_argument("--format", choices=SCENE_FORMATS, default="auto")
    p.add_argument("--vocab", default="mpcat40", help="label set of official compact_occ.npy files (mpcat40, nyu40, replica, global)")
    p.add_argument("--method", choices=("fast", "dense"), default="fast")
    p.add_argument("-o", "--out", type=Path, help="contact sheet PNG")
    p.add_argument("--npz", type=Path, help="maps as {plane}_{depth|rgb|label} arrays")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ssomotion.occupancy import BodyFrame, compute_triplanes
    from ssomotion.occupancy.sheet import contact_sheet, save_maps_npz
    from ssomotion.occupancy.sources import occupancy_from_path

    occ = occupancy_from_path(args.source, args.format, args.vocab, progress=True)
    frame = BodyFrame.from_heading_deg(args.pelvis, args.heading)
    maps = compute_triplanes(occ, frame, method=args.method)
    out = args.out if args.out or args.npz else Path(f"{args.source.stem}_triplane.png")
    if out:
        print(f"wrote contact sheet {contact_sheet(maps, out)}")
    if args.npz:
        print(f"wrote maps {save_maps_npz(maps, args.npz)}")
    return 0
