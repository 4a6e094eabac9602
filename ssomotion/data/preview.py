"""Off-screen strips of motion frames (pyvista), for looking at retargeted and generated data.

A strip is one row per clip; each row shows a few frames of the clip as body meshes, side by
side, seen from the body's side (perpendicular to its first heading), over a floor, with
optional scene meshes (a seat, a bed) drawn in grey.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from ssomotion.body.motion import Motion
from ssomotion.io import atomic_path

SKIN = (0.83, 0.69, 0.55)
PROP = (0.62, 0.64, 0.68)


@dataclass
class StripRow:
    """One row of a strip.

    Attributes:
        motion: the clip (Z-up world).
        frames: frame indices to draw.
        title: caption of the row.
        spacing: metres between consecutive drawn frames along the view's horizontal axis
            (0 = draw each frame where it is, e.g. a walk that moves on by itself).
        props: extra ``(vertices (V, 3), faces (F, 3))`` meshes, moved with frame 0's copy.
        view: horizontal viewing direction (2,) in the world; None = from the body's left.
    """

    motion: Motion
    frames: Sequence[int]
    title: str = ""
    spacing: float = 0.0
    props: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)
    view: tuple[float, float] | None = None


def render_strip(rows: Sequence[StripRow], path: str | Path, body_model, width: int = 1800, row_height: int = 420,
                 caption: str = "") -> Path:  # fmt: skip
    """Render ``rows`` to the PNG ``path`` (atomic); returns the path."""
    import pyvista as pv

    path = Path(path)
    plotter = pv.Plotter(off_screen=True, shape=(len(rows), 1), window_size=(width, row_height * len(rows)), border=False)
    faces = np.hstack([np.full((len(body_model.faces), 1), 3), body_model.faces]).ravel()
    for r, row in enumerate(rows):
        plotter.subplot(r, 0)
        plotter.set_background("white")
        verts = row.motion.replace(params=row.motion.params[list(row.frames)], actions=()).vertices(body_model)
        joints0 = row.motion.replace(params=row.motion.params[:1], actions=()).joints(body_model)[0]
        if row.view is not None:
            side = np.array([row.view[0], row.view[1], 0.0])
        else:  # look at the body's left side: from -x of the body frame (its left)
            x = joints0[2] - joints0[1]
            side = -np.array([x[0], x[1], 0.0])
        side /= np.linalg.norm(side)
        along = np.cross([0.0, 0.0, 1.0], side)  # screen right, for a camera looking along -side
        lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
        for k, v in enumerate(verts):
            v = v + k * row.spacing * along
            plotter.add_mesh(pv.PolyData(v, faces), color=SKIN, smooth_shading=True, specular=0.2)
            lo, hi = np.minimum(lo, v.min(0)), np.maximum(hi, v.max(0))
        for k in range(len(verts) if row.spacing else 1):
            for pv_, pf in row.props:
                shifted = np.asarray(pv_) + k * row.spacing * along
                plotter.add_mesh(pv.PolyData(shifted, np.hstack([np.full((len(pf), 1), 3), pf]).ravel()), color=PROP,
                                 smooth_shading=False, opacity=0.85)  # fmt: skip
                lo, hi = np.minimum(lo, shifted.min(0)), np.maximum(hi, shifted.max(0))
        centre = 0.5 * (lo + hi)
        size = hi - lo
        floor = pv.Plane(center=(centre[0], centre[1], 0.0), direction=(0, 0, 1), i_size=size[0] + 1.0, j_size=size[1] + 1.0)
        plotter.add_mesh(floor, color=(0.90, 0.90, 0.92), lighting=False)
        eye = centre + 10.0 * side + np.array([0.0, 0.0, 1.2])
        plotter.camera_position = [tuple(eye), tuple(centre), (0.0, 0.0, 1.0)]
        plotter.enable_parallel_projection()
        extent_h = abs(size @ np.abs(along)) + 0.4  # horizontal extent on screen
        aspect = width / row_height
        plotter.camera.parallel_scale = 0.55 * max(hi[2] - min(lo[2], 0.0) + 0.2, extent_h / aspect)
        if row.title:
            plotter.add_text(row.title, position="upper_left", font_size=11, color="black")
        if r == len(rows) - 1 and caption:
            plotter.add_text(caption, position="lower_right", font_size=9, color="dimgray")
    with atomic_path(path, suffix=".png") as tmp:
        plotter.screenshot(str(tmp))
    plotter.close()
    return path
