"""``ssomotion scene``: make and convert scenes (``generate``, ``voxelize``)."""

from __future__ import annotations

import argparse
from pathlib import Path

SCENE_KINDS = ("cluttered", "demo")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("scene", help="generate procedural rooms and convert scenes",
                       description="Scene tools. Run 'ssomotion scene ACTION --help' for an action's options.")
    actions = p.add_subparsers(dest="scene_command", metavar="ACTION")
    _register_generate(actions)
    _register_voxelize(actions)
    p.set_defaults(func=lambda args: _usage(p))


def _usage(p: argparse.ArgumentParser) -> int:
    p.print_help()
    return 2


# --------------------------------------------------------------------------- generate
def _register_generate(actions: argparse._SubParsersAction) -> None:
    g = actions.add_parser("generate", help="write a procedural room (PLY with labels + objects JSON)",
                           description="Write DIR/{name}.ply (binary: x, y, z, red, green, blue, label, instance "
                                       "per vertex) and DIR/{name}.objects.json (objects with category, label, "
                                       "bbox, yaw and support surfaces).")
    g.add_argument("--kind", choices=SCENE_KINDS, default="cluttered",
                   help="cluttered: DIMOS-style random room from --seed; demo: the fixed living room")
    g.add_argument("--seed", type=int, default=0, help="seed of a cluttered room (ignored for --kind demo)")
    g.add_argument("-o", "--out", type=Path, required=True, metavar="DIR", help="output folder")
    g.set_defaults(func=run_generate)


def run_generate(args: argparse.Namespace) -> int:
    from ssomotion.scene.loaders import save_scene, sidecar_path
    from ssomotion.scene.rooms import cluttered_room, demo_room

    scene = demo_room() if args.kind == "demo" else cluttered_room(args.seed)
    ply = save_scene(scene, Path(args.out) / f"{scene.name}.ply")
    print(f"wrote {ply} ({len(scene.vertices)} vertices, {len(scene.objects)} objects)")
    print(f"wrote {sidecar_path(ply)}")
    return 0


# --------------------------------------------------------------------------- voxelize
def _register_voxelize(actions: argparse._SubParsersAction) -> None:
    from ssomotion.formats import SCENE_FORMATS

    v = actions.add_parser("voxelize", help="scene semantic occupancy (SSO) of a scene file",
                           description="Voxelise SCENE (PROX, PROX-E, Replica, any mesh, or an SSO to convert) "
                                       "into an SSO: ssomotion .npz, or the official compact_occ.npy + info JSON "
                                       "when OUT ends in .npy.")
    v.add_argument("scene", type=Path, metavar="SCENE")
    v.add_argument("--format", choices=SCENE_FORMATS, default="auto")
    v.add_argument("--labels", type=Path, help="labels JSON for a generic mesh")
    v.add_argument("--voxel", type=float, default=None, help="voxel edge in metres (default: the paper's 0.04)")
    v.add_argument("--vocab", default="mpcat40",
                   help="label set of official compact_occ.npy files, read or written (mpcat40, nyu40, replica, global)")
    v.add_argument("-o", "--out", type=Path, required=True, metavar="OUT", help="OUT.npz or OUT/compact_occ.npy")
    v.set_defaults(func=run_voxelize)


def run_voxelize(args: argparse.Namespace) -> int:
    from ssomotion.errors import ValueRangeError
    from ssomotion.occupancy import voxelize, write_compact_occ
    from ssomotion.occupancy.sources import is_sso_path, occupancy_from_path
    from ssomotion.scene import load_scene
    from ssomotion.semantics.vocab import get_vocabulary

    from ssomotion.occupancy.config import DEFAULT_VOXEL

    if args.voxel is None:
        args.voxel = DEFAULT_VOXEL.voxel
    if not args.voxel > 0:
        raise ValueRangeError(f"--voxel must be > 0 metres, got {args.voxel}")
    if args.out.suffix not in (".npz", ".npy"):
        raise ValueRangeError(f"-o {args.out}: expected a .npz (ssomotion SSO) or .npy (official compact_occ) path")
    if args.labels is not None and not is_sso_path(args.scene):
        occ = voxelize(load_scene(args.scene, format=args.format, labels=args.labels), voxel=args.voxel, progress=True)
    else:
        occ = occupancy_from_path(args.scene, args.format, args.vocab, voxel=args.voxel, progress=True)
    if args.out.suffix == ".npy":
        npy, info = write_compact_occ(occ, args.out, get_vocabulary(args.vocab))
        print(f"wrote {npy} and {info} ({len(occ)} voxels, labels in {args.vocab})")
    else:
        print(f"wrote {occ.save(args.out)} ({len(occ)} voxels, grid {occ.grid_size.tolist()}, {occ.voxel_size} m)")
    return 0
