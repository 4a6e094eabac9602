"""A scene mesh drawn with its walls cut away on the camera's side: the one such drawing,
used by the viewer's scene layer (``viewer.renderables.SceneMesh``) and the motion videos
(:class:`ssomotion.synthesis.video.MotionView`).

The mesh is two actors over one set of vertices: the room (every face but the walls) and
the walls, whose faces :meth:`CutawayMesh.cut_for_view` replaces when the camera turns
(:mod:`ssomotion.render.cutaway`: which wall faces lie between the camera and the room's
centre). pyvista is imported when one is made. Units: metres, world Z up.
"""

from __future__ import annotations

import numpy as np

from ssomotion.render.cutaway import cut_direction, cut_key, cut_mask

#: How the scene's surfaces are lit (pyvista ``add_mesh`` keywords), in the viewer and the videos.
SCENE_STYLE = dict(ambient=0.25, diffuse=0.8, specular=0.05)


def faces_cells(faces: np.ndarray) -> np.ndarray:
    """``(F, 3)`` triangles -> VTK's flat cell array ``[3, a, b, c, 3, ...]`` (int64)."""
    return np.column_stack([np.full(len(faces), 3, np.int64), faces]).ravel()


class CutawayMesh:
    """``faces (F, 3)`` over ``vertices (V, 3)`` with per-vertex ``colors (V, 3) uint8``,
    ``walls (F,) bool`` marking the faces a cut-away may hide; actors named ``NAME_room`` and
    ``NAME_walls`` on ``plotter``. ``center (3,)``: the room's centre the cut is taken about
    (default: the vertices' box centre)."""

    def __init__(self, plotter, vertices: np.ndarray, faces: np.ndarray, colors: np.ndarray, walls: np.ndarray,
                 name: str = "scene", center: np.ndarray | None = None) -> None:
        import pyvista as pv

        vertices, faces, walls = np.asarray(vertices, np.float64), np.asarray(faces, np.int64), np.asarray(walls, bool)
        if center is None:
            center = (vertices.min(0) + vertices.max(0)) / 2 if len(vertices) else np.zeros(3)
        self.center = np.asarray(center, np.float64)
        self.wall_ids = np.flatnonzero(walls)  # (W,) indices of the wall faces in ``faces``
        self.wall_faces = faces[walls]
        self.wall_centers = vertices[self.wall_faces].mean(1) if len(self.wall_faces) else np.zeros((0, 3))
        self.hidden = np.zeros(len(self.wall_ids), bool)  # (W,) the wall faces cut now
        self.walls: pv.PolyData | None = None
        self.actors: dict[str, object] = {}
        self._key: tuple | None = None
        style = dict(scalars="colors", rgb=True, show_scalar_bar=False, reset_camera=False, render=False,
                     pickable=False, **SCENE_STYLE)
        for part, sel in (("room", np.flatnonzero(~walls)), ("walls", self.wall_ids)):
            if len(sel) == 0:
                continue
            pd = pv.PolyData(vertices, faces_cells(faces[sel]))
            pd.point_data["colors"] = np.asarray(colors)
            self.actors[part] = plotter.add_mesh(pd, name=f"{name}_{part}", **style)
            if part == "walls":
                self.walls = pd

    def cut(self, hide: np.ndarray) -> None:
        """Hide the wall faces ``hide (W,) bool`` (and show the others)."""
        self.hidden = np.asarray(hide, bool)
        if self.walls is None:
            return
        keep = self.wall_faces[~self.hidden]
        self.walls.faces = faces_cells(keep) if len(keep) else np.zeros(0, np.int64)

    def cut_for_view(self, position, focal, mode: str) -> bool:
        """Cut the walls for a camera at ``position`` looking at ``focal`` in wall ``mode``
        (``cutaway`` / ``solid`` / ``hidden``); only when the cut changes (a 5-degree turn, a
        new mode). Returns whether it changed."""
        key = cut_key(position, focal, mode)
        if key == self._key:
            return False
        self._key = key
        self.cut(cut_mask(self.wall_centers, self.center, cut_direction(position, focal, mode), mode))
        return True

    def show(self, on: bool) -> None:
        """Show or hide both actors (the walls stay hidden while every wall face is cut)."""
        for part, actor in self.actors.items():
            actor.SetVisibility(bool(on) and (part != "walls" or self.walls.n_cells > 0))


__all__ = ["CutawayMesh", "SCENE_STYLE", "faces_cells"]
