"""Off-screen mp4 of a motion in its scene (pyvista; camera following the body)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ssomotion.conventions import FPS
from ssomotion.io import atomic_path


def render_motion_video(ctx, params: np.ndarray, body, path: str | Path, fps: int = FPS,
                        size: tuple[int, int] = (640, 480), stride: int = 1) -> Path:
    """Render ``params (T, 69)`` in ``ctx``'s scene to ``path`` (mp4, atomic)."""
    import imageio.v2 as imageio
    import pyvista as pv
    import torch

    with torch.no_grad():
        out = body(torch.as_tensor(np.asarray(params, np.float32)))
    verts, faces = out.vertices.numpy(), np.asarray(out.faces)
    pl = pv.Plotter(off_screen=True, window_size=size)
    if ctx.scene is not None:
        sc = ctx.scene
        mesh = pv.PolyData(sc.vertices, np.hstack([np.full((len(sc.faces), 1), 3), sc.faces]).ravel())
        mesh.point_data["rgb"] = sc.colors
        pl.add_mesh(mesh, scalars="rgb", rgb=True)
    else:
        pts = pv.PolyData(ctx.occ.centers())
        pts.point_data["rgb"] = ctx.occ.rgb
        pl.add_mesh(pts, scalars="rgb", rgb=True, point_size=4, render_points_as_spheres=False)
    cells = np.hstack([np.full((len(faces), 1), 3), faces]).ravel()
    body_mesh = pv.PolyData(verts[0].copy(), cells)
    pl.add_mesh(body_mesh, color=(0.85, 0.62, 0.45), smooth_shading=True)
    pl.add_text("built-in mannequin (not SMPL-X)" if "mannequin" in body.describe() else body.describe(),
                font_size=8, position="lower_left")
    path = Path(path)
    with atomic_path(path, suffix=".mp4") as tmp:
        writer = imageio.get_writer(str(tmp), fps=fps // stride, codec="libx264", quality=7, macro_block_size=8)
        try:
            for t in range(0, len(verts), stride):
                body_mesh.points = verts[t]
                pelvis = out.joints[t, 0].numpy()
                pl.camera.focal_point = pelvis
                pl.camera.position = pelvis + np.array([1.2, -1.8, 2.4])  # above and behind, inside most rooms
                pl.camera.up = (0, 0, 1)
                pl.render()
                writer.append_data(pl.screenshot(return_img=True))
        finally:
            writer.close()
            pl.close()
    return path
