"""``ssomotion scene``: make and convert scenes (``generate``; ``voxelize`` to come)."""

from __future__ import annotations

import argparse
from pathlib import Path

SCENE_KINDS = ("cluttered", "demo")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("scene", help="generate procedural rooms and convert scenes",
                       description="Scene tools. Run 'ssomotion scene ACTION --help' for an action's options.")
    actions = p.add_subparsers(dest="scene_command", metavar="ACTION")
    _register_generate(actions)
    # _register_voxelize(actions)  -- the lead adds `ssomotion scene voxelize` here.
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
