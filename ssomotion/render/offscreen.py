"""The off-screen pyvista pieces every headless picture uses: one body colour, meshes from
triangle arrays, a scene split into the faces shown and the wall faces a cut-away may hide,
screenshots written atomically, and the mp4 writer.

The pose gallery (:mod:`ssomotion.body.render`), the data strips
(:mod:`ssomotion.data.preview`), the motion videos (:mod:`ssomotion.synthesis.video`) and
the contact sheets of ``scripts/render_frames.py`` all draw through these. pyvista is
imported when a function runs, so importing this module costs nothing.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from ssomotion.io import atomic_path

#: The body's colour in every headless picture (RGB, 0-1).
SKIN = (0.83, 0.69, 0.55)
#: Props drawn beside a body (a seat, a bed) where there is no scene.
PROP = (0.62, 0.64, 0.68)
#: A plain floor plane.
FLOOR = (0.90, 0.90, 0.92)


def plotter(size: tuple[int, int], shape: tuple[int, int] = (1, 1)):
    """An off-screen ``pyvista.Plotter`` of ``size = (width, height)`` pixels in all, with
    ``shape = (rows, columns)`` sub-views and no borders."""
    import pyvista as pv

    return pv.Plotter(off_screen=True, shape=shape, window_size=tuple(size), border=False)


def mesh(vertices: np.ndarray, faces: np.ndarray, rgb: np.ndarray | None = None):
    """A ``pyvista.PolyData`` of triangles ``faces (F, 3)`` over ``vertices (V, 3)``, with
    per-vertex colours ``rgb (V, 3)`` as the point array ``"rgb"`` when given."""
    import pyvista as pv

    m = pv.PolyData.from_regular_faces(np.asarray(vertices), np.asarray(faces))
    if rgb is not None:
        m.point_data["rgb"] = np.asarray(rgb)
    return m


def scene_faces(scene, hidden: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """The scene's triangles split by label: ``(shown (F1, 3), hidden (F2, 3))``, hidden
    being the faces of the ``hidden`` classes (walls, ceiling: what a cut-away leaves out)."""
    from ssomotion.semantics.groups import label_mask

    faces = np.asarray(scene.faces)
    is_hidden = label_mask(tuple(hidden))[scene.face_label_array()]
    return faces[~is_hidden], faces[is_hidden]


def scene_mesh(scene, faces: np.ndarray):
    """The scene's triangles ``faces (F, 3)`` with its vertex colours (see :func:`mesh`)."""
    return mesh(scene.vertices, faces, scene.colors)


#: Frame sizes of the mp4s are multiples of this (H.264 macro blocks: no rescaling).
MACRO_BLOCK = 8


def mp4_writer(path: str | Path, fps: float):
    """An imageio writer of an H.264 mp4 at ``fps`` (imageio's ffmpeg, ``libx264``, quality 7,
    macro blocks of :data:`MACRO_BLOCK`); ``append_data((H, W, 3) uint8)``, then ``close()``.
    The one video setting of ``synthesize --video`` and the viewer's ``Record video…``."""
    import imageio.v2 as imageio

    return imageio.get_writer(str(path), fps=fps, codec="libx264", quality=7, macro_block_size=MACRO_BLOCK)


def save_png(pl, path: str | Path) -> Path:
    """Write the plotter's picture to the PNG ``path`` atomically and close the plotter."""
    path = Path(path)
    try:
        with atomic_path(path, suffix=".png") as tmp:
            pl.screenshot(str(tmp))
    finally:
        pl.close()
    return path


__all__ = ["SKIN", "PROP", "FLOOR", "MACRO_BLOCK", "plotter", "mesh", "scene_faces", "scene_mesh", "mp4_writer", "save_png"]
