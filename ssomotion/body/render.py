"""Off-screen pictures of posed bodies (pyvista), labelled with the model actually used."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from ssomotion.body.poses import named_pose
from ssomotion.render import offscreen


def render_poses(body_model, poses: list[str], path: str | Path, size: tuple[int, int] = (480, 720)) -> Path:
    """Render ``body_model`` in each named pose side by side (Z-up world, floor at z = 0,
    seen from the front-left) to the PNG ``path``, written atomically. The picture is
    captioned with :meth:`BodyModel.describe`."""
    import pyvista as pv

    width, height = size
    plotter = offscreen.plotter((width * len(poses), height), shape=(1, len(poses)))
    faces = np.asarray(body_model.faces)
    for i, name in enumerate(poses):
        params = named_pose(name, body_model)
        with torch.no_grad():
            vertices = body_model(torch.tensor(params)[None]).vertices[0].cpu().numpy()
        plotter.subplot(0, i)
        plotter.set_background("white")
        plotter.add_mesh(offscreen.mesh(vertices, faces), color=offscreen.SKIN, smooth_shading=True, specular=0.2)
        lo, hi = vertices.min(0), vertices.max(0)
        centre = 0.5 * (lo + hi)
        floor = pv.Plane(center=(centre[0], centre[1], 0.0), direction=(0, 0, 1), i_size=hi[0] - lo[0] + 0.6, j_size=hi[1] - lo[1] + 0.6)
        plotter.add_mesh(floor, color=offscreen.FLOOR, lighting=False)
        if name == "sit":
            plotter.add_mesh(_seat(vertices), color=(0.66, 0.56, 0.48))
        view = np.array([-0.45, 0.85, 0.28])
        plotter.camera_position = [tuple(centre + 5.0 * view), tuple(centre), (0.0, 0.0, 1.0)]
        plotter.renderer.reset_camera(bounds=(lo[0], hi[0], lo[1], hi[1], lo[2], hi[2]))
        plotter.camera.zoom(1.1)
        plotter.add_text(name, position="upper_left", font_size=12, color="black")
        if i == 0:
            plotter.add_text(body_model.describe(), position="lower_left", font_size=9, color="dimgray")
    return offscreen.save_png(plotter, path)


def _seat(vertices: np.ndarray):
    """A stool under a sitting body: top at the lowest point under the buttocks."""
    import pyvista as pv

    z = vertices[:, 2]
    hips = vertices[(z > 0.15) & (z < np.percentile(z, 60))]
    back = hips[hips[:, 1] < np.percentile(hips[:, 1], 30)]
    top = float(back[:, 2].min())
    x0, x1 = back[:, 0].min() - 0.05, back[:, 0].max() + 0.05
    y0 = back[:, 1].min() - 0.03
    return pv.Box(bounds=(x0, x1, y0, y0 + 0.32, 0.0, top))
