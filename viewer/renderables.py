"""What the 3D view draws, as renderables over any ``pyvista.Plotter``.

Each :class:`Renderable` owns its actors and updates them from a
:class:`~viewer.session.Session` in :meth:`Renderable.sync`, given the set of
:class:`~viewer.session.Change` since the last sync. :class:`SceneView` holds them all, the
camera framing and the screen-to-world ray of picking. The Qt window and the off-screen
renderer use the same :class:`SceneView`: the window on its ``QtInteractor``, the headless
path on ``pyvista.Plotter(off_screen=True)``.
"""

from __future__ import annotations

import math
import warnings
from typing import Iterable, Sequence

import numpy as np
import pyvista as pv

from ssomotion.render import offscreen
from ssomotion.render.cutaway import cut_direction, cut_key, cut_mask  # noqa: F401 (cut_mask: the viewer's layers)
from ssomotion.render.scene_mesh import CutawayMesh, faces_cells
from ssomotion.occupancy.frame import sensor_points
from ssomotion.semantics.palette import label_palette
from ssomotion.semantics.vocab import GLOBAL
from ssomotion.body.skeleton import BODY_PARENTS
from viewer.geometry import WALL_LABELS, sensor_box_edges
from viewer.session import SENSOR_POINT_STRIDE, Change, Session

ALL_CHANGES = frozenset(Change)

# colours (RGB 0..255 or names), one place
BODY_RGB = np.array([196, 204, 218], np.uint8)
STANDIN_RGB = np.array([240, 170, 90], np.uint8)
PENETRATION_RGB = np.array([225, 30, 30], np.uint8)
SKELETON_COLOR = "#1d3557"
SENSOR_BOX_COLOR = "#ff8c00"
START_COLOR = "#2a9d8f"
GOAL_COLOR = "#e63946"
TASK_COLOR = "#f4a100"
PATH_COLOR = "#3a86ff"
TRAJECTORY_COLOR = "#8d99ae"
PREVIEW_COLOR = "#9b5de5"
BACKGROUND = ("#f4f5f7", "#c9ced6")  # top, bottom

#: Above this many voxels the SSO layer draws square points instead of cubes.
MAX_VOXEL_CUBES = 40_000


def _box_corners(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``(8, 3)`` corners of the box ``[lo, hi]``."""
    return np.array([[(hi if i & b else lo)[k] for k, b in enumerate((1, 2, 4))] for i in range(8)])


def _polyline(points: np.ndarray) -> pv.PolyData:
    return pv.lines_from_points(np.asarray(points, np.float64))


def _segments(pairs: np.ndarray) -> pv.PolyData:
    """``(S, 2, 3)`` segments as one line PolyData."""
    pts = np.asarray(pairs, np.float64).reshape(-1, 3)
    n = len(pts) // 2
    lines = np.column_stack([np.full(n, 2), np.arange(0, 2 * n, 2), np.arange(1, 2 * n, 2)]).ravel()
    return pv.PolyData(pts, lines=lines)


def cutaway_view(plotter: pv.Plotter, mode: str) -> tuple[tuple, np.ndarray | None]:
    """``(key, horizontal view direction)`` of the wall cut-away for the current camera
    (:mod:`ssomotion.render.cutaway`); the key changes only when the cut changes. The
    direction is None when no wall is cut (``solid``, ``hidden`` or a top-down view)."""
    cam = plotter.camera
    return cut_key(cam.position, cam.focal_point, mode), cut_direction(cam.position, cam.focal_point, mode)


def vertex_normals(vertices: np.ndarray, faces: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """``(V, 3) float32`` area-weighted unit vertex normals of a triangle mesh (into ``out``
    when given: the body's normals array, updated in place every frame). Each face's
    cross product (twice its area along its normal) is summed onto its three corners
    (coordinates as separate contiguous arrays: about 1 ms for the 21k-face mannequin)."""
    f = np.asarray(faces, np.int64)
    x, y, z = np.ascontiguousarray(np.asarray(vertices, np.float32).T)
    f0, f1, f2 = f[:, 0], f[:, 1], f[:, 2]
    ax, ay, az = x[f0], y[f0], z[f0]
    ux, uy, uz = x[f1] - ax, y[f1] - ay, z[f1] - az
    wx, wy, wz = x[f2] - ax, y[f2] - ay, z[f2] - az
    corners = np.concatenate([f0, f1, f2])
    acc = np.stack([np.bincount(corners, np.tile(c, 3), minlength=len(x))
                    for c in (uy * wz - uz * wy, uz * wx - ux * wz, ux * wy - uy * wx)], axis=1)
    acc /= np.maximum(np.sqrt((acc * acc).sum(axis=1, keepdims=True)), 1e-12)
    if out is None or out.shape != acc.shape or out.dtype != np.float32:
        return acc.astype(np.float32)
    out[:] = acc
    return out


def _write_points(pd: pv.PolyData, points: np.ndarray) -> None:
    """Overwrite ``pd``'s points in place (same count), without a new VTK array."""
    arr = pd.points
    if arr.shape == points.shape:
        arr[:] = points
        pd.GetPoints().Modified()
    else:
        pd.points = points


def _write_array(pd: pv.PolyData, name: str, values: np.ndarray) -> None:
    """Overwrite point array ``name`` of ``pd`` in place (same shape and dtype)."""
    arr = pd.point_data[name]
    if arr.shape == values.shape and arr.dtype == values.dtype:
        arr[:] = values
        pd.GetPointData().GetArray(name).Modified()
    else:
        pd.point_data[name] = values


class Renderable:
    """A group of actors drawn from session state."""

    #: session layer switch that shows / hides this renderable (None: always)
    layer: str | None = None

    def __init__(self) -> None:
        self.actors: dict[str, object] = {}

    def sync(self, plotter: pv.Plotter, session: Session, changes: frozenset[Change]) -> None:
        raise NotImplementedError

    def visible(self, session: Session) -> bool:
        return self.layer is None or bool(session.layers.get(self.layer, True))

    def _show(self, on: bool) -> None:
        for a in self.actors.values():
            a.SetVisibility(bool(on))

    def _remove(self, plotter: pv.Plotter, *names: str) -> None:
        for n in names or tuple(self.actors):
            a = self.actors.pop(n, None)
            if a is not None:
                plotter.remove_actor(a, render=False)


# =========================================================================== scene
class CutawayLayer(Renderable):
    """A scene layer whose wall elements are cut away on the camera side.

    :meth:`sync` (shared by the scene mesh and the SSO voxels) builds the actors again only
    when :meth:`content_key` changes (a new scene or colour mode), re-cuts the walls only
    when the view turned (:func:`cutaway_view`) and then shows or hides the layer.
    Subclasses implement :meth:`content_key`, :meth:`_build` and :meth:`_cut`.
    """

    #: build (and keep cutting) while the layer is switched off; False = build on first show
    build_when_hidden = True

    def __init__(self) -> None:
        super().__init__()
        self._key: tuple | None = None
        self._source = None  # what the key's id() refers to, kept alive so the id stays unique
        self._cut_key: tuple | None = None

    def content_key(self, session: Session) -> tuple:
        """What the actors are built from (an object's id and the colour mode)."""
        raise NotImplementedError

    def source(self, session: Session):
        return session.prepared

    def sync(self, plotter, session, changes):
        on = self.visible(session)
        if on or self.build_when_hidden:
            key = self.content_key(session)
            if key != self._key:
                self._key, self._source = key, self.source(session)
                self._build(plotter, session)
                self._cut_key = None
            self.update_cutaway(plotter, session)
        self._show(on)

    def update_cutaway(self, plotter, session) -> None:
        """Hide the wall elements between the camera and the room centre (``cutaway``), all
        walls (``hidden``) or none (``solid``); cheap when the view did not turn."""
        if not self.actors:
            return
        key, horiz = cutaway_view(plotter, session.walls)
        if key == self._cut_key:
            return
        self._cut_key = key
        self._cut(plotter, session, horiz)
        self._show(self.visible(session))  # a wall actor may have become empty, or not any more

    def _build(self, plotter, session) -> None:
        raise NotImplementedError

    def _cut(self, plotter, session, horiz: np.ndarray | None) -> None:
        raise NotImplementedError


class SceneMesh(CutawayLayer):
    """The scene mesh (vertex colours or semantic colours), walls as a separate actor so
    they can be cut away on the camera side or hidden. While a motion plays, a big scene is
    drawn from its coarser playback preview (``PreparedScene.playback_mesh``) and the full
    display mesh comes back on pause."""

    layer = "scene"

    def __init__(self) -> None:
        super().__init__()
        self._parts: dict[str, CutawayMesh] = {}
        self._center = np.zeros(3)
        self._playing = False
        self.hidden_faces: np.ndarray | None = None  # (F,) bool, for picking

    def content_key(self, session):
        return (id(session.prepared), session.scene_colors)

    @property
    def drawn(self) -> str | None:
        """Which mesh is drawn now: ``full``, ``playback`` (the coarser preview) or None."""
        if not self._parts:
            return None
        return "playback" if self._playing and "playback" in self._parts else "full"

    def _build(self, plotter, session) -> None:
        self._remove(plotter)
        self._parts = {}
        mesh = session.mesh
        if mesh is None:
            self.hidden_faces = None
            return
        self._center = (mesh.vertices.min(0) + mesh.vertices.max(0)) / 2
        self.hidden_faces = np.zeros(len(mesh.faces), bool)
        meshes = {"full": mesh}
        if session.prepared.playback_mesh is not None:
            meshes["playback"] = session.prepared.playback_mesh
        for part, m in meshes.items():
            colors = m.colors if session.scene_colors == "rgb" else label_palette()[m.vertex_labels]
            self._parts[part] = CutawayMesh(plotter, m.vertices, m.faces, colors, m.wall_faces,
                                            "scene" if part == "full" else f"scene_{part}", center=self._center)
            for name, actor in self._parts[part].actors.items():
                self.actors[name if part == "full" else f"{part}_{name}"] = actor

    def _cut(self, plotter, session, horiz) -> None:
        for name, part in self._parts.items():
            hide = cut_mask(part.wall_centers, part.center, horiz, session.walls)
            part.cut(hide)
            if name == "full":
                self.hidden_faces[:] = False
                self.hidden_faces[part.wall_ids[hide]] = True

    def sync(self, plotter, session, changes):
        self._playing = bool(session.playing)
        super().sync(plotter, session, changes)

    def _show(self, on: bool) -> None:
        drawn = self.drawn
        for name, part in self._parts.items():
            part.show(on and name == drawn)


class Voxels(CutawayLayer):
    """The SSO voxels: cubes for small scenes, square points otherwise; wall voxels are cut
    away like the mesh walls. Built on first show."""

    layer = "voxels"
    build_when_hidden = False

    def content_key(self, session):
        return (id(session.occupancy), session.scene_colors)

    def source(self, session):
        return session.occupancy

    def _build(self, plotter, session) -> None:
        self._remove(plotter)
        occ = session.occupancy
        if occ is None or len(occ) == 0:
            return
        colors = occ.rgb if session.scene_colors == "rgb" else label_palette()[occ.label]
        centres = occ.centers()
        walls = WALL_LABELS[occ.label]
        self._centre = (occ.min_bound + occ.max_bound) / 2
        self._wall_centres, self._wall_colors = centres[walls], colors[walls]
        self._cubes = len(occ) <= MAX_VOXEL_CUBES
        self._voxel = occ.voxel_size
        self.actors["voxels"] = self._add(plotter, centres[~walls], colors[~walls], "voxels")
        self.actors["wall_voxels"] = self._add(plotter, self._wall_centres, self._wall_colors, "wall_voxels")

    def _cloud(self, centres: np.ndarray, colors: np.ndarray) -> pv.PolyData:
        cloud = pv.PolyData(centres if len(centres) else np.zeros((1, 3)))
        cloud.point_data["colors"] = colors if len(centres) else np.zeros((1, 3), np.uint8)
        if self._cubes:
            v = self._voxel
            cloud = cloud.glyph(geom=pv.Cube(x_length=v, y_length=v, z_length=v), orient=False, scale=False)
        return cloud

    def _add(self, plotter, centres, colors, name):
        style = dict(scalars="colors", rgb=True, name=name, reset_camera=False, render=False, pickable=False, show_scalar_bar=False)
        if not self._cubes:
            style.update(style="points", point_size=4, render_points_as_spheres=False)
        return plotter.add_mesh(self._cloud(centres, colors), **style)

    def _cut(self, plotter, session, horiz) -> None:
        keep = ~cut_mask(self._wall_centres, self._centre, horiz, session.walls)
        self._remove(plotter, "wall_voxels")
        if keep.any():
            self.actors["wall_voxels"] = self._add(plotter, self._wall_centres[keep], self._wall_colors[keep], "wall_voxels")
            self.actors["wall_voxels"].SetVisibility(self.visible(session))


# =========================================================================== body frame
class SensorBox(Renderable):
    """The sensor grid box (oriented with the body frame) and the body frame's axes."""

    layer = "sensor_box"

    def sync(self, plotter, session, changes):
        if session.prepared is None:
            self._show(False)
            return
        if changes & {Change.FRAME, Change.SCENE, Change.START, Change.MOTION} or not self.actors:
            frame = session.current_frame
            edges = sensor_box_edges(frame, session.grid)
            axes = np.array([[frame.pelvis, frame.to_world([0.5, 0, 0])], [frame.pelvis, frame.to_world([0, 0.5, 0])]])
            if "box" not in self.actors:
                self._box = _segments(edges)
                self.actors["box"] = plotter.add_mesh(self._box, color=SENSOR_BOX_COLOR, line_width=1.5, opacity=0.8, name="sensor_box",
                                                      reset_camera=False, render=False, pickable=False)
                self._axes = _segments(axes)
                self._axes.cell_data["colors"] = np.array([[230, 57, 70], [42, 157, 70]], np.uint8)
                self.actors["axes"] = plotter.add_mesh(self._axes, scalars="colors", rgb=True, line_width=4,
                                                       name="body_axes", reset_camera=False, render=False, pickable=False,
                                                       show_scalar_bar=False)
            else:
                _write_points(self._box, edges.reshape(-1, 3))
                _write_points(self._axes, axes.reshape(-1, 3))
        self._show(self.visible(session))


class SensorPoints(Renderable):
    """Every 10th sensor of the grid: occupied ones in their label colour, empty ones grey."""

    layer = "sensor_points"

    def sync(self, plotter, session, changes):
        on = self.visible(session) and session.prepared is not None
        if on and (changes & {Change.FRAME, Change.SCENE, Change.START, Change.MOTION, Change.LAYERS, Change.DISPLAY}
                   or not self.actors):
            occ = session.occupancy
            pts = sensor_points(session.current_frame, session.grid, stride=SENSOR_POINT_STRIDE).reshape(-1, 3)
            rows = occ.lookup(occ.voxel_of(pts))
            hit = rows >= 0
            colors = np.tile(np.array([150, 150, 150], np.uint8), (len(pts), 1))
            src = occ.rgb if session.scene_colors == "rgb" else label_palette()[occ.label]
            colors[hit] = src[rows[hit]]
            if "points" not in self.actors:
                self._cloud = pv.PolyData(pts)
                self._cloud.point_data["colors"] = colors
                self.actors["points"] = plotter.add_mesh(self._cloud, scalars="colors", rgb=True, style="points",
                                                         point_size=5, render_points_as_spheres=False, name="sensor_points",
                                                         reset_camera=False, render=False, pickable=False, show_scalar_bar=False)
            else:
                _write_points(self._cloud, pts)
                _write_array(self._cloud, "colors", colors)
        self._show(on)


# =========================================================================== body
#: Depth (metres) at which a penetrating vertex is drawn full red; shallower ones are blended.
FULL_RED_DEPTH = 0.05


def penetration_colors(colors: np.ndarray, penetrating: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """``colors (V, 3) uint8`` with the ``penetrating (V,)`` vertices blended toward red by
    ``depth (V,)`` metres (at least 30 %, full red from :data:`FULL_RED_DEPTH`)."""
    if not penetrating.any():
        return colors
    out = colors.copy()
    w = np.clip(depth[penetrating] / FULL_RED_DEPTH, 0.3, 1.0)[:, None]
    out[penetrating] = ((1 - w) * colors[penetrating] + w * PENETRATION_RGB).astype(np.uint8)
    return out


class Body(Renderable):
    """The posed body mesh with penetrating vertices (deeper than the measure's tolerance
    in the furniture or under the floor) in red, by depth, and its skeleton. Updated in place every frame: the same VTK arrays (points,
    normals; colours when the penetration changed), no new actors."""

    layer = "body"

    @property
    def vertex_colors(self) -> np.ndarray | None:
        """``(V, 3) uint8`` the body's vertex colours drawn now."""
        return None if "mesh" not in self.actors else np.array(self._mesh.point_data["colors"])

    @property
    def vertices(self) -> np.ndarray | None:
        """``(V, 3)`` the body's vertices drawn now."""
        return None if "mesh" not in self.actors else np.array(self._mesh.points)

    def sync(self, plotter, session, changes):
        if session.prepared is None:
            self._show(False)
            return
        if changes & {Change.FRAME, Change.SCENE, Change.START, Change.MOTION, Change.LAYERS} or not self.actors:
            st = session.body_state
            base = STANDIN_RGB if st.standin else BODY_RGB
            colors = np.tile(base, (len(st.vertices), 1))
            if session.layers["penetration"]:
                colors = penetration_colors(colors, st.penetrating, st.depth)
            bones = np.stack([st.joints[1:], st.joints[BODY_PARENTS[1:]]], 1)
            if "mesh" not in self.actors or self._n_verts != len(st.vertices):
                self._remove(plotter)
                self._n_verts = len(st.vertices)
                self._mesh = pv.PolyData(np.array(st.vertices, np.float32), faces_cells(st.faces))
                self._mesh.point_data["colors"] = colors
                self._mesh.point_data["Normals"] = vertex_normals(st.vertices, st.faces)
                self._normals = np.empty((len(st.vertices), 3), np.float32)
                self._mesh.point_data.active_normals_name = "Normals"
                self.actors["mesh"] = plotter.add_mesh(self._mesh, scalars="colors", rgb=True, specular=0.2, name="body",
                                                       reset_camera=False, render=False, pickable=False,
                                                       show_scalar_bar=False)
                self.actors["mesh"].prop.interpolation = "gouraud"  # smooth, with our normals (no VTK filter per frame)
                self._bones = _segments(bones)
                self.actors["bones"] = plotter.add_mesh(self._bones, color=SKELETON_COLOR, line_width=3, name="skeleton",
                                                        reset_camera=False, render=False, pickable=False)
                self._joints = pv.PolyData(st.joints.astype(np.float64))
                self.actors["joints"] = plotter.add_mesh(self._joints, color=SKELETON_COLOR, point_size=6,
                                                         render_points_as_spheres=True, name="joints",
                                                         reset_camera=False, render=False, pickable=False)
            else:
                # in place: the same VTK arrays, marked modified (no new actor, no new arrays)
                _write_points(self._mesh, st.vertices)
                if not np.array_equal(self._mesh.point_data["colors"], colors):  # penetration changed
                    _write_array(self._mesh, "colors", colors)
                _write_array(self._mesh, "Normals", vertex_normals(st.vertices, st.faces, out=self._normals))
                _write_points(self._bones, bones.reshape(-1, 3))
                _write_points(self._joints, st.joints)
        body_on, skel_on = self.visible(session), bool(session.layers["skeleton"])
        if "mesh" in self.actors:
            self.actors["mesh"].SetVisibility(body_on)
            self.actors["mesh"].GetProperty().SetOpacity(0.55 if skel_on else 1.0)
            self.actors["bones"].SetVisibility(skel_on)
            self.actors["joints"].SetVisibility(skel_on)


# =========================================================================== markers
def _disc(center, radius: float, z_offset: float = 0.01) -> pv.PolyData:
    return pv.Disc(center=(center[0], center[1], center[2] + z_offset), inner=0.0, outer=radius, c_res=36)


class Markers(Renderable):
    """Start (disc + heading arrow), walk goal (pin), task target (box + label)."""

    layer = "markers"

    def sync(self, plotter, session, changes):
        if changes & {Change.START, Change.SCENE} or "start" not in self.actors:
            self._remove(plotter, "start", "start_arrow")
            if session.prepared is not None:
                s = session.start
                h = math.radians(s.heading_deg)
                fwd = np.array([-math.sin(h), math.cos(h), 0.0])
                base = np.array([s.x, s.y, s.floor_z])
                self.actors["start"] = plotter.add_mesh(_disc(base, 0.28, 0.012), color=START_COLOR, opacity=0.85,
                                                        name="start", reset_camera=False, render=False, pickable=False)
                arrow = pv.Arrow(start=base + (0, 0, 0.03), direction=fwd, scale=0.55, tip_length=0.35,
                                 tip_radius=0.12, shaft_radius=0.04)
                self.actors["start_arrow"] = plotter.add_mesh(arrow, color=START_COLOR, name="start_arrow",
                                                              reset_camera=False, render=False, pickable=False)
        if changes & {Change.GOAL, Change.SCENE}:
            self._remove(plotter, "goal", "goal_pin", "goal_head")
            if session.goal is not None:
                g = np.asarray(session.goal)
                self.actors["goal"] = plotter.add_mesh(_disc(g, 0.22, 0.012), color=GOAL_COLOR, opacity=0.85,
                                                       name="goal", reset_camera=False, render=False, pickable=False)
                self.actors["goal_pin"] = plotter.add_mesh(pv.Cylinder(center=g + (0, 0, 0.45), direction=(0, 0, 1),
                                                                       radius=0.02, height=0.9),
                                                           color=GOAL_COLOR, name="goal_pin", reset_camera=False, render=False,
                                                           pickable=False)
                self.actors["goal_head"] = plotter.add_mesh(pv.Sphere(radius=0.08, center=g + (0, 0, 0.95)),
                                                            color=GOAL_COLOR, name="goal_head", reset_camera=False, render=False,
                                                            pickable=False)
        if changes & {Change.TASK, Change.SCENE}:
            self._remove(plotter, "task_box", "task_label")
            t = session.task
            if t is not None:
                obj = session.object_of(t.instance)
                if obj is not None:
                    (x0, y0, z0), (x1, y1, z1) = obj.bbox
                    shape = pv.Box(bounds=(x0, x1, y0, y1, z0, z1))
                    top = np.array([(x0 + x1) / 2, (y0 + y1) / 2, z1 + 0.15])
                else:
                    shape = pv.Sphere(radius=0.1, center=t.point)
                    top = np.asarray(t.point) + (0, 0, 0.25)
                self.actors["task_box"] = plotter.add_mesh(shape, color=TASK_COLOR, style="wireframe", line_width=3,
                                                           name="task_box", reset_camera=False, render=False, pickable=False)
                self.actors["task_label"] = plotter.add_point_labels(
                    top[None], [t.describe()], font_size=14, point_size=1, shape_color=TASK_COLOR, shape_opacity=0.85,
                    text_color="black", always_visible=True, name="task_label", reset_camera=False, render=False, show_points=False)
        self._show(self.visible(session))


class Paths(Renderable):
    """The planned path (``path`` layer) and the motion's pelvis track (``trajectory``)."""

    def sync(self, plotter, session, changes):
        if changes & {Change.PATH, Change.SCENE}:
            self._remove(plotter, "path")
            if session.planned_path is not None and len(session.planned_path) >= 2:
                self.actors["path"] = plotter.add_mesh(_polyline(session.planned_path + (0, 0, 0.02)), color=PATH_COLOR,
                                                       line_width=5, name="path", reset_camera=False, render=False, pickable=False)
        if changes & {Change.MOTION, Change.SCENE}:
            self._remove(plotter, "trajectory")
            tr = session.trajectory()
            if tr is not None and len(tr) >= 2:
                ground = tr.copy()
                ground[:, 2] = session.start.floor_z + 0.015
                self.actors["trajectory"] = plotter.add_mesh(_polyline(ground), color=TRAJECTORY_COLOR, line_width=3,
                                                             name="trajectory", reset_camera=False, render=False, pickable=False)
        for name in ("path", "trajectory"):
            if name in self.actors:
                self.actors[name].SetVisibility(bool(session.layers[name]))


class RolloutPreview(Renderable):
    """Ghost skeletons of the predicted clean motion ``x0`` of the current denoising step
    (every :attr:`every`-th frame), updated in place from step to step."""

    layer = "skeleton"
    every = 5

    def __init__(self) -> None:
        super().__init__()
        self._ghosts: pv.PolyData | None = None

    @property
    def ghost_points(self) -> np.ndarray | None:
        """``(2 S, 3)`` end points of the ghost bones drawn now (None: no preview)."""
        if "ghosts" not in self.actors or not self.actors["ghosts"].GetVisibility():
            return None
        return np.array(self._ghosts.points)

    def sync(self, plotter, session, changes):
        if Change.ROLLOUT in changes or Change.SCENE in changes:
            r = session.rollout
            if r is not None and r.preview_x0 is not None and len(r.preview_x0):
                joints = session.body.joints(r.preview_x0[:: self.every])
                bones = np.concatenate([np.stack([j[1:], j[BODY_PARENTS[1:]]], 1) for j in joints]).reshape(-1, 3)
                if self._ghosts is not None and "ghosts" in self.actors and self._ghosts.n_points == len(bones):
                    _write_points(self._ghosts, bones)
                else:
                    self._remove(plotter)
                    self._ghosts = _segments(bones.reshape(-1, 2, 3))
                    self.actors["ghosts"] = plotter.add_mesh(self._ghosts, color=PREVIEW_COLOR, line_width=2, opacity=0.6,
                                                             name="x0_preview", reset_camera=False, render=False,
                                                             pickable=False)
            else:
                self._remove(plotter)
                self._ghosts = None
        self._show(self.visible(session))


class Legend(Renderable):
    """Label legend of the scene when it is coloured by semantics."""

    layer = "legend"
    max_entries = 18

    def sync(self, plotter, session, changes):
        if not changes & {Change.SCENE, Change.DISPLAY, Change.LAYERS}:
            return
        plotter.remove_legend(render=False)
        if session.scene_colors != "semantic" or not self.visible(session) or session.prepared is None:
            return
        labels = session.mesh.vertex_labels if session.mesh is not None else session.occupancy.label
        ids, counts = np.unique(labels, return_counts=True)
        order = [i for i in ids[np.argsort(-counts)] if i != 0][: self.max_entries]
        pal = label_palette()
        entries = [[GLOBAL.names[i], pal[i] / 255.0] for i in sorted(order)]
        if entries:
            legend = plotter.add_legend(entries, bcolor="white", border=True, size=(0.11, 0.022 * len(entries) + 0.01),
                                        loc="lower right", face="rectangle")
            for i in range(len(entries)):  # readable text; the colour is in the swatch
                legend.SetEntryColor(i, 0.1, 0.1, 0.1)
                legend.SetEntrySymbol(i, _swatch(entries[i][1]))


def _swatch(rgb) -> pv.PolyData:
    """A filled square in colour ``rgb`` (0..1) for a legend entry."""
    sq = pv.Plane(i_resolution=1, j_resolution=1).triangulate()
    sq.point_data["colors"] = np.tile((np.asarray(rgb) * 255).astype(np.uint8), (sq.n_points, 1))
    return sq


class Overlay(Renderable):
    """Corner text: scene, body model (honest about stand-ins), frame, penetration.

    A plain ``vtkTextActor`` at a fixed size, updated only when the text changes: pyvista's
    corner annotation (``add_text(position="upper_left")``) searches a font size that fits
    the viewport every time its text changes, which cost 15-30 ms per played frame on
    software OpenGL."""

    font_size = 12

    def __init__(self) -> None:
        super().__init__()
        self.text = ""
        self._color = ""

    def sync(self, plotter, session, changes):
        if session.prepared is None:
            return
        st = session.body_state
        if session.showing == "motion" and session.motion is not None:
            m = session.motion
            where = f"frame {session.frame_index + 1}/{len(m)}  ({session.frame_index / m.fps:.2f} s)  {m.name}"
            action = m.frame_action(session.frame_index)
            if action:
                where += f"  · {action}"
        else:
            s = session.start
            where = f"start pose ({s.x:.2f}, {s.y:.2f}) m, heading {s.heading_deg:.0f} deg"
        note = f" ({session.penetration_note})" if session.penetration_note else ""
        lines = [session.scene_name, where, f"body: {session.body.describe()}",
                 f"penetration ({session.penetration_kind}): {st.depths.summary()}{note}" if session.layers["penetration"] else ""]
        text = "\n".join(line for line in lines if line)
        color = "#b5179e" if st.standin else "#222222"
        actor = self.actors.get("text")
        if actor is None:
            actor = pv.Text(text)
            actor.GetPositionCoordinate().SetCoordinateSystemToNormalizedViewport()
            actor.SetPosition(0.01, 0.99)
            tp = actor.GetTextProperty()
            tp.SetFontSize(self.font_size)
            tp.SetFontFamilyToArial()
            tp.SetJustificationToLeft()
            tp.SetVerticalJustificationToTop()
            plotter.add_actor(actor, reset_camera=False, name="overlay", pickable=False, render=False)
            self.actors["text"] = actor
            self.text = text
        if color != self._color:
            self._color = color
            actor.GetTextProperty().SetColor(pv.Color(color).float_rgb)
        if text != self.text:
            self.text = text
            actor.SetInput(text)


# =========================================================================== the view
class SceneView:
    """All renderables of a session on one plotter, camera framing and picking rays."""

    def __init__(self, plotter: pv.Plotter, session: Session):
        self.plotter = plotter
        self.session = session
        self.scene_mesh = SceneMesh()
        self.body = Body()
        self.preview = RolloutPreview()
        self.overlay = Overlay()
        self.markers = Markers()
        self.renderables: list[Renderable] = [
            self.scene_mesh, Voxels(), SensorBox(), SensorPoints(), self.body, self.markers, Paths(), self.preview,
            Legend(), self.overlay,
        ]  # fmt: skip
        plotter.set_background(BACKGROUND[1], top=BACKGROUND[0])
        self._framed_scene: int | None = None
        self._aa = False

    def set_antialiasing(self, on: bool) -> None:
        """FXAA on / off (costly on software OpenGL: use it for still images there)."""
        if on == self._aa:
            return
        self._aa = on
        with warnings.catch_warnings():  # off-screen EGL builds fall back to SSAA, with a warning
            warnings.simplefilter("ignore")
            self.plotter.enable_anti_aliasing("fxaa") if on else self.plotter.disable_anti_aliasing()

    def set_multisampling(self, samples: int) -> None:
        """MSAA samples of the render window (0 = off)."""
        self.plotter.render_window.SetMultiSamples(int(samples))

    def tune_for_software_gl(self) -> None:
        """Settings for a software OpenGL (llvmpipe): a frame there costs CPU time per pixel
        and per light. No multi-sampling, one headlight instead of pyvista's five-light kit
        (the look barely changes: the kit's key light comes from near the camera too) and
        plain alpha blending instead of order-independent transparency (only the
        translucent body and start disc use it). Together they halve the render time."""
        self.set_multisampling(0)
        ren = self.plotter.renderer
        ren.RemoveAllLights()
        ren.AddLight(pv.Light(light_type="headlight"))
        ren.SetUseOIT(False)

    def software_gl(self) -> bool:
        """Whether the render window runs on a software OpenGL (llvmpipe, softpipe, swrast)."""
        try:
            caps = self.plotter.ren_win.ReportCapabilities().lower()
        except Exception:
            return False
        return any(name in caps for name in ("llvmpipe", "softpipe", "swrast", "software rasterizer"))

    def sync(self, changes: Iterable[Change] = ALL_CHANGES) -> None:
        """Update all actors for ``changes`` (and frame the camera on a new scene)."""
        changes = frozenset(changes)
        if Change.SCENE in changes and self.session.prepared is not None and self._framed_scene != id(self.session.prepared):
            self._framed_scene = id(self.session.prepared)
            self.reset_camera()
        for r in self.renderables:
            r.sync(self.plotter, self.session, changes)

    def on_camera_moved(self) -> None:
        """Call after the user turned the view: updates the wall cut-away."""
        for r in self.renderables:
            if hasattr(r, "update_cutaway") and r.visible(self.session):
                r.update_cutaway(self.plotter, self.session)

    # ------------------------------------------------------------------ camera
    def reset_camera(self, azimuth_deg: float = 20.0, elevation_deg: float | None = None, margin: float = 0.03) -> None:
        """Look at the scene from the south (``azimuth`` toward east) and from above, as close
        as fits the viewport with ``margin``: the floor box up to 1.5 m must fit across (the
        side walls are cut away), the box up to the wall tops (at most 3 m) must fit from
        top to bottom and is centred."""
        occ = self.session.occupancy
        if occ is None:
            return
        lo, hi = occ.min_bound.copy(), occ.max_bound.copy()
        low_hi, tall_hi = hi.copy(), hi.copy()
        low_hi[2] = min(hi[2], lo[2] + 1.5)
        tall_hi[2] = min(hi[2], lo[2] + 3.0)
        low, tall = _box_corners(lo, low_hi), _box_corners(lo, tall_hi)
        centre = (lo + tall_hi) / 2
        w, h = self.plotter.window_size
        if elevation_deg is None:  # tall viewports look down more steeply, using their height
            elevation_deg = 50.0 + 25.0 * float(np.clip(h / max(w, 1) - 0.6, 0.0, 0.8))
        az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
        direction = np.array([math.sin(az) * math.cos(el), -math.cos(az) * math.cos(el), math.sin(el)])
        cam = self.plotter.camera
        cam.up = (0.0, 0.0, 1.0)
        distance = float(np.linalg.norm(tall_hi - lo)) * 1.5
        for _ in range(6):  # perspective: refine until the boxes just fit
            cam.focal_point = centre
            cam.position = centre + direction * distance
            self.plotter.renderer.ResetCameraClippingRange()
            xy_low = np.array([self.world_to_display(c) for c in low])
            xy_tall = np.array([self.world_to_display(c) for c in tall])
            mid = np.array([(xy_low[:, 0].min() + xy_low[:, 0].max()) / 2, (xy_tall[:, 1].min() + xy_tall[:, 1].max()) / 2])
            centre = self._display_to_plane(mid, centre, direction)
            extent = max(np.ptp(xy_low[:, 0]) / (w * (1 - 2 * margin)), np.ptp(xy_tall[:, 1]) / (h * (1 - 2 * margin)))
            distance *= extent
        cam.focal_point = centre
        cam.position = centre + direction * distance
        self.plotter.renderer.ResetCameraClippingRange()
        self.on_camera_moved()

    def _display_to_plane(self, xy, point, normal) -> np.ndarray:
        """World point where the ray through display ``xy`` meets the plane through
        ``point`` with ``normal``."""
        o, d = self.display_ray(*xy)
        t = float(np.dot(point - o, normal) / np.dot(d, normal))
        return o + t * d

    # ------------------------------------------------------------------ picking
    def display_ray(self, x: float, y: float) -> tuple[np.ndarray, np.ndarray]:
        """World ray ``(origin, unit direction)`` through display pixel ``(x, y)`` (VTK
        display coordinates: origin bottom-left, render-window pixels)."""
        ren = self.plotter.renderer
        pts = []
        for z in (0.0, 1.0):
            ren.SetDisplayPoint(float(x), float(y), z)
            ren.DisplayToWorld()
            w = np.array(ren.GetWorldPoint(), np.float64)
            pts.append(w[:3] / w[3])
        d = pts[1] - pts[0]
        return pts[0], d / np.linalg.norm(d)

    def world_to_display(self, point) -> tuple[float, float]:
        """VTK display coordinates of a world point."""
        ren = self.plotter.renderer
        ren.SetWorldPoint(*np.asarray(point, float), 1.0)
        ren.WorldToDisplay()
        x, y, _ = ren.GetDisplayPoint()
        return float(x), float(y)

    def hidden_faces(self) -> np.ndarray | None:
        """``(F,) bool`` display-mesh faces not drawn now (cut-away walls), for picking."""
        return self.scene_mesh.hidden_faces


def render_offscreen(session: Session, size: tuple[int, int] = (1400, 900), extra: Sequence[Renderable] = ()) -> np.ndarray:
    """Render the 3D view of ``session`` without a window: ``(H, W, 3) uint8``; ``extra``
    renderables (e.g. :class:`viewer.compare.GhostBody`) are drawn after the body."""
    plotter = offscreen.plotter(size)
    try:
        view = SceneView(plotter, session)
        at = view.renderables.index(view.body) + 1
        view.renderables[at:at] = list(extra)
        view.set_antialiasing(True)
        view.sync()
        plotter.render()
        return np.asarray(plotter.screenshot(return_img=True))
    finally:
        plotter.close()
