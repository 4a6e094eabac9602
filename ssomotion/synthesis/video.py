"""Off-screen mp4 of a motion in its scene (pyvista).

The camera is the viewer's follow camera (:class:`~ssomotion.render.camera.FollowCamera`):
it keeps the body's bounding box in view and is never placed inside a wall or behind
furniture (the ray from the body to it is marched through the scene's SSO voxels). The
wall faces (:data:`~ssomotion.semantics.groups.WALL_CLASSES`) on the camera's side of the
room are cut away as in the viewer (the same :class:`~ssomotion.render.scene_mesh.CutawayMesh`). One
:class:`MotionView` draws the frames; :func:`render_motion_video` writes them to an mp4.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ssomotion.conventions import FPS
from ssomotion.io import atomic_path
from ssomotion.render import offscreen


class MotionView:
    """Frames of a posed motion in a scene, off-screen (see the module docstring).

    Args:
        ctx: the scene (:class:`~ssomotion.synthesis.api.SceneContext`: ``scene`` mesh or
            None, ``occ``).
        verts: ``(T, V, 3)`` posed body vertices, world metres; faces: ``(F, 3)``.
        size: ``(width, height)`` pixels.
        walls: ``cutaway`` (default), ``solid`` or ``hidden``.
        label: text in the lower left corner (the body model's name).
    """

    def __init__(self, ctx, verts: np.ndarray, faces: np.ndarray, size: tuple[int, int] = (640, 480),
                 walls: str = "cutaway", label: str = ""):
        import pyvista as pv

        from ssomotion.render.camera import FollowCamera

        self.ctx, self.verts, self.walls = ctx, np.asarray(verts, np.float32), walls
        self.plotter = pl = offscreen.plotter(size)
        self.camera = FollowCamera()
        self.scene_mesh = None
        occ = ctx.occ
        if ctx.scene is not None:
            self._add_scene(ctx.scene)
        else:
            pts = pv.PolyData(occ.centers())
            pts.point_data["rgb"] = occ.rgb
            pl.add_mesh(pts, scalars="rgb", rgb=True, point_size=4, render_points_as_spheres=False)
        self.body = offscreen.mesh(self.verts[0].copy(), faces)
        self.body_actor = pl.add_mesh(self.body, color=offscreen.SKIN, smooth_shading=True)
        if label:
            pl.add_text(label, font_size=8, position="lower_left")

    def _add_scene(self, sc) -> None:
        """The scene mesh with its walls (:data:`~ssomotion.semantics.groups.WALL_CLASSES`)
        cut away per view, as the viewer draws it (:class:`~ssomotion.render.scene_mesh.CutawayMesh`)."""
        from ssomotion.render.scene_mesh import CutawayMesh
        from ssomotion.semantics.groups import WALL_CLASSES, label_mask

        walls = label_mask(WALL_CLASSES)[sc.face_label_array()]
        self.scene_mesh = CutawayMesh(self.plotter, sc.vertices, sc.faces, sc.colors, walls)

    def frame(self, t: int) -> np.ndarray:
        """``(H, W, 3) uint8`` image of frame ``t``."""
        from ssomotion.render.camera import apply_camera

        v = self.verts[t]
        self.body.points = v
        cam = self.plotter.camera
        w, h = self.plotter.window_size
        position, focal = self.camera.place(self.ctx.occ, v.min(axis=0), v.max(axis=0), cam.view_angle, w / h)
        if self.scene_mesh is not None:
            self.scene_mesh.cut_for_view(position, focal, self.walls)
        apply_camera(self.plotter, position, focal)
        self.plotter.render()
        return self.plotter.screenshot(return_img=True)

    def project(self, points: np.ndarray) -> np.ndarray:
        """``(N, 2)`` pixel coordinates (x right, y down) of world ``points (N, 3)`` in the
        last frame's view."""
        ren = self.plotter.renderer
        _, h = self.plotter.window_size
        out = np.empty((len(points), 2))
        for i, p in enumerate(np.asarray(points, np.float64)):
            ren.SetWorldPoint(float(p[0]), float(p[1]), float(p[2]), 1.0)
            ren.WorldToDisplay()
            x, y, _ = ren.GetDisplayPoint()
            out[i] = (x, h - 1 - y)
        return out

    def close(self) -> None:
        self.plotter.close()


def render_motion_video(ctx, params: np.ndarray, body, path: str | Path, fps: int = FPS,
                        size: tuple[int, int] = (640, 480), stride: int = 1, walls: str = "cutaway") -> Path:
    """Render ``params (T, 69)`` in ``ctx``'s scene to ``path`` (mp4, atomic)."""
    import torch

    with torch.no_grad():
        out = body(torch.as_tensor(np.asarray(params, np.float32)))
    label = "built-in mannequin (not SMPL-X)" if "mannequin" in body.describe() else body.describe()
    view = MotionView(ctx, out.vertices.numpy(), np.asarray(out.faces), size, walls, label)
    path = Path(path)
    try:
        with atomic_path(path, suffix=".mp4") as tmp:
            writer = offscreen.mp4_writer(tmp, max(1, fps // stride))
            try:
                for t in range(0, len(view.verts), stride):
                    writer.append_data(view.frame(t))
            finally:
                writer.close()
    finally:
        view.close()
    return path
