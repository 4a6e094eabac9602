"""Seat and lying surfaces of an object: annotated, or found in the SSO.

A surface is a dict in the format of the procedural furniture annotations
(:mod:`ssomotion.scene.furniture`), world coordinates, metres:

* ``{"kind": "seat", "height": h, "polygon": [[x, y], ...], "front": [fx, fy]}``: ``front``
  is the unit direction a sitter faces (away from the back-rest);
* ``{"kind": "lie", "height": h, "polygon": [...], "head": [hx, hy]}``: ``head`` points to
  the head end (headboard, pillow).

Objects without annotations (PROX-E, Replica, SSO files) get one surface from their voxels
(:func:`surface_from_occupancy`): the largest near-horizontal layer of the object's highest
voxels per column in the height band (0.3-0.8 m above the floor), as a minimum-area
rectangle; the front of a seat
points away from the occupancy that rises above it (a back-rest), or, without one, to the
side with the least occupancy beyond the edge; the head of a bed is the end with the tall
occupancy (headboard), else the end nearer to other occupancy (a wall).
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
from scipy import ndimage

from ssomotion.errors import SSOMotionError
from ssomotion.occupancy.sso import SceneOccupancy
from ssomotion.scene.scene import SceneObject
from ssomotion.synthesis.config import DEFAULT_NAVIGATION, SurfaceConfig

Surface = dict[str, Any]


def rectangle(points: np.ndarray, pad: float = 0.0, step_deg: float = 1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Minimum-area oriented rectangle of ``(n, 2)`` points (angles searched every
    ``step_deg``; ties go to the smallest angle, so grid-aligned shapes stay aligned).

    Returns ``(corners (4, 2) counter-clockwise, centre (2,), axes (2, 2) rows = long, short
    unit axes, half extents (2,) along them)``; each half extent is padded by ``pad``.
    """
    angles = np.radians(np.arange(0.0, 90.0, step_deg))
    u = np.stack([np.cos(angles), np.sin(angles)], 1)  # (A, 2)
    v = np.stack([-u[:, 1], u[:, 0]], 1)
    pu, pv = points @ u.T, points @ v.T  # (n, A)
    area = (np.ptp(pu, 0) + 2 * pad) * (np.ptp(pv, 0) + 2 * pad)
    k = int(np.flatnonzero(area <= area.min() + 1e-9)[0])
    axes = np.stack([u[k], v[k]])
    lo, hi = np.array([pu[:, k].min(), pv[:, k].min()]) - pad, np.array([pu[:, k].max(), pv[:, k].max()]) + pad
    if hi[1] - lo[1] > hi[0] - lo[0]:  # long axis first, keeping the frame right-handed
        axes, lo, hi = np.stack([axes[1], -axes[0]]), np.array([lo[1], -hi[0]]), np.array([hi[1], -lo[0]])
    centre = ((lo + hi) / 2) @ axes
    half = (hi - lo) / 2
    corners = centre + (np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * half) @ axes
    return corners, centre, axes, half


def polygon_frame(surface: Surface) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(polygon (n, 2), centroid (2,), area m^2)`` of a surface."""
    p = np.asarray(surface["polygon"], float)
    x, y = p[:, 0], p[:, 1]
    a = 0.5 * (x * np.roll(y, -1) - np.roll(x, -1) * y)
    area = a.sum()
    if abs(area) < 1e-12:
        return p, p.mean(0), 0.0
    cx = ((x + np.roll(x, -1)) * a).sum() / (3 * area)
    cy = ((y + np.roll(y, -1)) * a).sum() / (3 * area)
    return p, np.array([cx, cy]), float(abs(area))


def inside_polygon(xy: Sequence[float], polygon: np.ndarray) -> bool:
    """Whether ``xy`` lies inside ``polygon`` (even-odd rule)."""
    x, y = float(xy[0]), float(xy[1])
    p = np.asarray(polygon, float)
    inside = False
    for (x0, y0), (x1, y1) in zip(p, np.roll(p, -1, axis=0)):
        if (y0 > y) != (y1 > y) and x < x0 + (y - y0) * (x1 - x0) / (y1 - y0):
            inside = not inside
    return inside


# --------------------------------------------------------------------------- from the SSO
def object_voxels(occ: SceneOccupancy, obj: SceneObject) -> np.ndarray:
    """``(M, 3) int64`` voxel indices of ``obj``: its label's voxels inside its bbox."""
    bbox = np.asarray(obj.bbox, float)
    c = occ.centers()
    pad = 0.5 * occ.voxel_size
    sel = (occ.label == obj.label) & np.all((c >= bbox[0] - pad) & (c <= bbox[1] + pad), axis=1)
    return occ.index[sel].astype(np.int64)


def _band_counts(occ: SceneOccupancy, floor_z: float) -> np.ndarray:
    """``(gx, gy) int`` occupied voxels per column in the navigation obstacle band."""
    lo, hi = DEFAULT_NAVIGATION.obstacle_band
    z = occ.layer_z(occ.index[:, 2]) - floor_z
    sel = (z > lo) & (z < hi)
    counts = np.zeros((int(occ.grid_size[0]), int(occ.grid_size[1])), np.int64)
    np.add.at(counts, (occ.index[sel, 0], occ.index[sel, 1]), 1)
    return counts


def strip_occupancy(occ: SceneOccupancy, floor_z: float, centre: np.ndarray, direction: np.ndarray,
                    depth_from: float, depth: float, half_width: float, counts: np.ndarray | None = None) -> float:
    """Occupied voxels per m^2 in the strip ``depth_from .. depth_from + depth`` beyond
    ``centre`` along ``direction`` (width ``2 half_width``), heights in the obstacle band."""
    counts = _band_counts(occ, floor_z) if counts is None else counts
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    side = np.array([-d[1], d[0]])
    vs = occ.voxel_size
    s = np.arange(depth_from + vs / 2, depth_from + depth, vs)
    t = np.arange(-half_width + vs / 2, half_width, vs)
    pts = centre + s[:, None, None] * d + t[None, :, None] * side
    ij = np.floor((pts - occ.min_bound[:2]) / vs).astype(np.int64).reshape(-1, 2)
    inside = ((ij >= 0) & (ij < counts.shape)).all(1)
    total = counts[ij[inside, 0], ij[inside, 1]].sum() + (~inside).sum() * 10  # off the scene counts as blocked
    return float(total) / max(len(ij) * vs * vs, 1e-9)


def _top_layer(top: np.ndarray, vs: float, min_area: float, min_width: float) -> np.ndarray | None:
    """The surface among the top voxels ``top (N, 3)`` (one per column, grid indices): of the
    three-voxel height layers, the one whose largest 8-connected patch is biggest, among
    the patches at least ``min_area`` m^2 with a short side of at least ``min_width`` m;
    that patch's voxels, or None. (The layer with the most columns is not it: an
    armchair's two arm tops together outnumber its seat.)"""
    ks = top[:, 2]
    best, best_area = None, 0.0
    for k in np.unique(ks):
        layer = top[np.abs(ks - k) <= 1]
        lo_ij = layer[:, :2].min(0)
        mask = np.zeros(layer[:, :2].max(0) - lo_ij + 1, bool)
        mask[tuple((layer[:, :2] - lo_ij).T)] = True
        comp, _ = ndimage.label(mask, structure=np.ones((3, 3), bool))
        ids = comp[tuple((layer[:, :2] - lo_ij).T)]
        patch = layer[ids == np.bincount(ids)[1:].argmax() + 1]
        cells = np.unique(patch[:, :2], axis=0)
        area = len(cells) * vs * vs
        if area < min_area or area <= best_area:
            continue
        if min_width > 0 and 2 * rectangle(cells * vs, pad=vs / 2)[3].min() < min_width:
            continue
        best, best_area = patch, area
    return best


def surface_from_occupancy(occ: SceneOccupancy, obj: SceneObject, kind: str, floor_z: float,
                           config: SurfaceConfig = SurfaceConfig()) -> Surface | None:
    """The seat (``kind="seat"``) or lying surface (``"lie"``) of ``obj`` found in ``occ``,
    or None when the object has no large enough near-horizontal top in the height band."""
    vox = object_voxels(occ, obj)
    if len(vox) == 0:
        return None
    vs = occ.voxel_size
    order = np.lexsort((-vox[:, 2], vox[:, 1], vox[:, 0]))  # per column, highest first
    v_sorted = vox[order]
    first = np.concatenate([[True], np.any(np.diff(v_sorted[:, :2], axis=0) != 0, axis=1)])
    top = v_sorted[first]  # the object's highest voxel of each column
    z = occ.layer_z(top[:, 2])
    lo, hi = config.seat_band if kind == "seat" else config.lie_band
    top = top[(z - floor_z >= lo) & (z - floor_z <= hi)]
    if len(top) == 0:
        return None
    layer = _top_layer(top, vs, config.min_seat_area if kind == "seat" else config.min_lie_area,
                       config.min_seat_width if kind == "seat" else 0.0)
    if layer is None:
        return None
    cells = np.unique(layer[:, :2], axis=0)
    height = float(np.median(occ.layer_z(layer[:, 2])))
    xy = occ.cell_xy(cells)
    corners, centre, axes, half = rectangle(xy, pad=vs / 2)
    vz = occ.layer_z(vox[:, 2])
    tall = occ.cell_xy(vox[vz > height + config.tall_above, :2])
    lean = tall.mean(0) - centre if len(tall) >= 5 else np.zeros(2)
    counts = _band_counts(occ, floor_z)
    out: Surface = {"kind": "lie" if kind == "lie" else "seat", "height": height, "polygon": corners.tolist(), "source": "occupancy"}
    if kind == "seat":
        dirs = [axes[0], -axes[0], axes[1], -axes[1]]
        halves = [half[0], half[0], half[1], half[1]]
        widths = [half[1], half[1], half[0], half[0]]
        if np.linalg.norm(lean) > 0.03:
            back = max(dirs, key=lambda d: float(d @ lean))
            front = -back
        else:
            front = min(zip(dirs, halves, widths), key=lambda t: strip_occupancy(occ, floor_z, centre, t[0], t[1], config.probe, t[2], counts))[0]
        out["front"] = [float(front[0]), float(front[1])]
    else:
        u = axes[0]
        along = float(((tall - centre) @ u).mean()) if len(tall) >= 5 else 0.0
        if abs(along) < 0.05:
            beyond = [strip_occupancy(occ, floor_z, centre, s * u, half[0], 0.3, half[1], counts) for s in (1, -1)]
            along = 1.0 if beyond[0] >= beyond[1] else -1.0
        head = u if along > 0 else -u
        out["head"] = [float(head[0]), float(head[1])]
    return out


# --------------------------------------------------------------------------- choosing
def seat_on_lie_surface(lie: Surface, occ: SceneOccupancy, floor_z: float, depth: float,
                        near_xy: Sequence[float] | None = None, config: SurfaceConfig = SurfaceConfig()) -> Surface:
    """A seat strip of ``depth`` metres along the freer long edge of a lying surface (sitting
    on a bed's side), facing out of the bed; ties go to the side nearer ``near_xy``."""
    p, centre, _ = polygon_frame(lie)
    head = np.asarray(lie["head"], float)
    head = head / np.linalg.norm(head)
    side = np.array([head[1], -head[0]])
    counts = _band_counts(occ, floor_z)
    options = []
    for s in (side, -side):
        edge = float(((p - centre) @ s).max())
        half_len = float(((p - centre) @ head).max())
        free = strip_occupancy(occ, floor_z, centre, s, edge, config.probe, min(half_len, 0.5), counts)
        near = 0.0 if near_xy is None else float(np.linalg.norm(centre + edge * s - np.asarray(near_xy, float)[:2]))
        options.append((round(free, 1), near, s, edge))
    _, _, s, edge = min(options, key=lambda o: (o[0], o[1]))
    a, b = edge - depth, edge
    strip = [centre + s * a - 0.3 * head, centre + s * b - 0.3 * head, centre + s * b + 0.3 * head, centre + s * a + 0.3 * head]
    return {"kind": "seat", "height": float(lie["height"]), "polygon": [list(map(float, q)) for q in strip],
            "front": [float(s[0]), float(s[1])], "source": "lie-edge"}


def object_surfaces(obj: SceneObject, kind: str, occ: SceneOccupancy, floor_z: float,
                    config: SurfaceConfig = SurfaceConfig()) -> list[Surface]:
    """The annotated surfaces of ``kind`` (``seat`` / ``lie``) of ``obj``, or the one found
    in the SSO when it has no annotations at all; [] when there is none."""
    if obj.surfaces:
        return [dict(s) for s in obj.surfaces if s["kind"] == kind]
    found = surface_from_occupancy(occ, obj, kind, floor_z, config)
    return [] if found is None else [found]


def _short_side(surface: Surface) -> float:
    return float(2 * rectangle(np.asarray(surface["polygon"], float))[3].min())


#: The surface kind each interaction action uses (``Scene`` object surfaces' ``kind``).
SURFACE_KINDS: dict[str, str] = {"sit": "seat", "lie": "lie"}


def surface_kind(action: str) -> str:
    """The surface kind (``seat`` / ``lie``) that ``action`` (``sit`` / ``lie``) uses."""
    if action not in SURFACE_KINDS:
        raise SSOMotionError(f"target poses exist for sit and lie, not {action!r}")
    return SURFACE_KINDS[action]


def choose_surface(obj: SceneObject, action: str, occ: SceneOccupancy, floor_z: float, near_xy: Sequence[float] | None,
                   bed_edge_depth: float, config: SurfaceConfig = SurfaceConfig()) -> Surface:
    """The surface ``action`` (``sit`` / ``lie``) uses on ``obj``: the seat (or lying
    surface) whose centroid is nearest ``near_xy`` (default: the object's centre); sitting
    on an object with only a lying surface (a bed), or whose SSO top is deeper than
    ``config.max_seat_depth``, uses a strip along its edge.

    Raises :class:`SSOMotionError` when the object offers nothing to sit / lie on.
    """
    kind = surface_kind(action)
    surfaces = object_surfaces(obj, kind, occ, floor_z, config)
    if kind == "seat" and not obj.surfaces and surfaces and _short_side(surfaces[0]) > config.max_seat_depth:
        surfaces = []  # a bed-sized top found in the SSO: sit on its edge
    if not surfaces and kind == "seat":
        lies = object_surfaces(obj, "lie", occ, floor_z, config)
        if lies:
            surfaces = [seat_on_lie_surface(lies[0], occ, floor_z, bed_edge_depth, near_xy, config)]
    if not surfaces:
        what = "seat" if kind == "seat" else "surface large enough to lie on"
        raise SSOMotionError(f"{obj.category} #{obj.instance} has no {what} (looked for a flat top "
                             f"{config.seat_band[0]:.1f}-{config.seat_band[1]:.1f} m above the floor)")
    ref = np.asarray(obj.bbox, float)[:, :2].mean(0) if near_xy is None else np.asarray(near_xy, float)[:2]
    return min(surfaces, key=lambda s: float(np.linalg.norm(polygon_frame(s)[1] - ref)))
