"""Contact sheets of a synthesised motion, to look at it as a person would (a dev tool).

    .venv/bin/python scripts/render_frames.py MOTION.npz [--scene SCENE] -o OUT_PREFIX [--frames 8]

Renders ``--frames`` evenly spaced frames (always the worst furniture and the worst floor
frame of the penetration measure among them) twice: from the side and from behind the
body's final facing, with the walls and the ceiling left out, penetrating vertices red.
Writes ``OUT_PREFIX_side.png`` and ``OUT_PREFIX_behind.png`` (one row of tiles each).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("motion", type=Path)
    ap.add_argument("--scene", type=Path, default=None, help="scene file (default: the demo room)")
    ap.add_argument("--frames", type=int, default=8)
    ap.add_argument("-o", "--out", type=Path, required=True)
    args = ap.parse_args()
    torch.set_num_threads(1)

    from matplotlib.colors import to_hex

    from ssomotion.body.model import default_body_model
    from ssomotion.body.motion_file import read_motion_file
    from ssomotion.evaluation.whole_motion import facing
    from ssomotion.occupancy.voxelizer import voxelize
    from ssomotion.penetration import PenetrationMeasure, vertex_penetration
    from ssomotion.scene.loaders import load_scene
    from ssomotion.scene.rooms import demo_room
    from ssomotion.render import offscreen
    from ssomotion.semantics.groups import CEILING_CLASSES

    motion = read_motion_file(args.motion).motion
    scene = demo_room() if args.scene is None else load_scene(args.scene)
    measure = PenetrationMeasure.of_scene(voxelize(scene), scene)
    body = default_body_model()
    with torch.no_grad():
        out = body(torch.as_tensor(np.asarray(motion.params, np.float32)))
    verts, joints, faces = out.vertices.numpy(), out.joints.numpy(), np.asarray(out.faces)
    prof = vertex_penetration(verts, measure)
    picks = set(np.linspace(0, len(verts) - 1, args.frames).round().astype(int).tolist())
    picks |= {i for i in (prof.objects.worst, prof.floor.worst) if i >= 0}
    picks = sorted(picks)
    shown, _ = offscreen.scene_faces(scene, ("wall", "door", "window", "curtain", "blinds") + CEILING_CLASSES)
    room = offscreen.scene_mesh(scene, shown)
    f_end = facing(joints[-1])
    views = {"side": np.array([-f_end[1], f_end[0]]), "behind": -f_end}
    for name, d in views.items():
        tiles = []
        for t in picks:
            pl = offscreen.plotter((360, 420))
            pl.add_mesh(room, scalars="rgb", rgb=True)
            m = offscreen.mesh(verts[t].copy(), faces)
            obj, flo = measure.depths(verts[t])
            m.point_data["pen"] = ((obj > 0.01) | (flo > 0.01)).astype(float)
            pl.add_mesh(m, scalars="pen", cmap=[to_hex(offscreen.SKIN), "#ff0000"], clim=(0, 1), show_scalar_bar=False)
            pelvis = joints[t, 0]
            pl.camera.focal_point = (pelvis[0], pelvis[1], 0.7)
            pl.camera.position = (pelvis[0] + 2.6 * d[0], pelvis[1] + 2.6 * d[1], 1.4)
            pl.camera.up = (0, 0, 1)
            act = motion.actions[t] if motion.actions else ""
            pl.add_text(f"{t} {act} f{prof.floor.depth[t] * 100:.0f} o{prof.objects.depth[t] * 100:.0f}cm", font_size=9)
            tiles.append(pl.screenshot(return_img=True))
            pl.close()
        sheet = np.concatenate(tiles, axis=1)
        import imageio.v2 as imageio

        path = args.out.with_name(f"{args.out.name}_{name}.png")
        imageio.imwrite(path, sheet)
        print(path)


if __name__ == "__main__":
    main()
