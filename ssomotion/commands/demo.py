"""``ssomotion demo``: the main job on the built-in demo room, headless.

Generates the demo room, voxelises it (4 cm SSO), and writes the six tri-plane maps for a
standing pose next to a chair as a PNG contact sheet (plus the scene, SSO and maps files).
"""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="run the pipeline on the built-in demo room and write its outputs")
    p.add_argument("--out", type=Path, default=Path("out/demo"), metavar="DIR")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import time

    from ssomotion.occupancy import BodyFrame, compute_triplanes, voxelize
    from ssomotion.occupancy.sheet import contact_sheet, save_maps_npz
    from ssomotion.scene import save_scene
    from ssomotion.scene.rooms import DEMO_STAND_POSE, demo_room

    out: Path = args.out
    t0 = time.perf_counter()
    room = demo_room()
    ply = save_scene(room, out / f"{room.name}.ply")
    print(f"scene      {ply}  ({len(room.faces)} triangles, {len(room.objects)} objects: "
          f"{', '.join(sorted({o.category for o in room.objects}))})")
    occ = voxelize(room)
    sso = occ.save(out / f"{room.name}_sso.npz")
    print(f"SSO        {sso}  ({len(occ)} voxels of {occ.voxel_size * 100:.0f} cm)")
    x, y, heading = DEMO_STAND_POSE
    frame = BodyFrame.from_heading_deg([x, y, 0.93], heading)
    maps = compute_triplanes(occ, frame)
    sheet = contact_sheet(maps, out / "triplane_sheet.png",
                          title=f"demo room: standing next to a chair at ({x:.2f}, {y:.2f}), heading {heading:.0f} deg")
    npz = save_maps_npz(maps, out / "triplane_maps.npz")
    print(f"maps       {npz}")
    print(f"contact sheet {sheet}")
    print(f"done in {time.perf_counter() - t0:.1f} s")
    return 0
