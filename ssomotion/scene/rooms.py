"""Procedural rooms: a floor slab, four walls (no ceiling) and furniture from
:mod:`ssomotion.scene.furniture`, as one labelled :class:`~ssomotion.scene.scene.Scene`.

Conventions of every room built here:

* World frame Z up, metres; the floor's top is z = 0 and the room is centred on the origin.
* Per-vertex labels: ``floor`` for the slab, ``wall`` for the walls, the piece's global
  label for furniture.
* Per-vertex instance ids: -1 for the floor and the walls (they are not objects); the
  furniture pieces are numbered 1, 2, ... in placement order and ``Scene.objects`` holds one
  :class:`~ssomotion.scene.scene.SceneObject` per piece with that id.
* ``Scene.meta``: ``generator``, ``floor`` (``[[xmin, ymin], [xmax, ymax]]``),
  ``wall_height``, ``footprints`` (``[{"instance", "footprint": 4 x [x, y]}]``, oriented
  rectangles) and, for :func:`cluttered_room`, ``seed`` and ``placement_region``.
* Headings/yaws: the yaw of the front (+y) axis about +z, counter-clockwise, 0 = facing +y.
"""

from __future__ import annotations

import math
from types import MappingProxyType
from typing import Any, Mapping, Sequence

import numpy as np

from ssomotion.errors import SSOMotionError, ValueRangeError
from ssomotion.scene.furniture import (
    WOODS,
    FABRICS,
    LINENS,
    Furniture,
    Materials,
    build_furniture,
    place,
    rotation_2d,
)
from ssomotion.scene.primitives import Mesh, box_mesh
from ssomotion.scene.scene import Scene
from ssomotion.semantics.vocab import GLOBAL

FLOOR_RGB = (188, 170, 146)
WALL_RGB = (232, 228, 218)
FLOOR_THICKNESS = 0.05
WALL_THICKNESS = 0.10

#: DIMOS-style upper bounds on the number of pieces per category in a cluttered room.
CLUTTER_CAPS: Mapping[str, int] = MappingProxyType(
    {"armchair": 4, "chair": 4, "bed": 1, "sofa": 2, "desk": 2, "dining_table": 2})


# --------------------------------------------------------------------------- footprints
def footprints_overlap(a: np.ndarray, b: np.ndarray, clearance: float = 0.0) -> bool:
    """Whether two convex polygons come closer than ``clearance`` (separating-axis test).

    Args:
        a, b: ``(N, 2)`` / ``(M, 2)`` convex polygons (either winding), metres.
        clearance: required gap, metres. The polygons count as apart when some edge
            normal of either separates their projections by at least ``clearance``; this
            is exact for ``clearance = 0`` and conservative (may report overlap for a gap
            slightly larger than ``clearance`` at corners) otherwise.
    """
    a, b = np.asarray(a, float), np.asarray(b, float)
    for poly in (a, b):
        edges = np.roll(poly, -1, axis=0) - poly
        normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        pa, pb = a @ normals.T, b @ normals.T  # (N, k), (M, k)
        gap = np.maximum(pb.min(0) - pa.max(0), pa.min(0) - pb.max(0))
        if np.any(gap >= clearance):
            return False
    return True


def _inside(poly: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    return bool(np.all(poly >= lo) and np.all(poly <= hi))


# --------------------------------------------------------------------------- assembly
def _shell_parts(lo: np.ndarray, hi: np.ndarray, wall_height: float) -> list[tuple[Mesh, int]]:
    """Floor slab (top at z = 0) and four walls standing just outside ``[lo, hi]``."""
    t, f = WALL_THICKNESS, FLOOR_THICKNESS
    (x0, y0), (x1, y1) = lo, hi
    floor, wall = GLOBAL.id_of("floor"), GLOBAL.id_of("wall")
    boxes = [
        ((x0, y0, -f), (x1, y1, 0.0), floor),
        ((x0 - t, y1, -f), (x1 + t, y1 + t, wall_height), wall),
        ((x0 - t, y0 - t, -f), (x1 + t, y0, wall_height), wall),
        ((x1, y0, -f), (x1 + t, y1, wall_height), wall),
        ((x0 - t, y0, -f), (x0, y1, wall_height), wall),
    ]
    return [(box_mesh(np.array([b0, b1], float)), label) for b0, b1, label in boxes]


def furnished_room(
    name: str,
    pieces: Sequence[Furniture],
    floor_lo: Sequence[float],
    floor_hi: Sequence[float],
    wall_height: float,
    source: str,
    meta: Mapping[str, Any] | None = None,
) -> Scene:
    """Assemble floor, walls and placed ``pieces`` into one :class:`Scene`.

    Args:
        name: scene name.
        pieces: placed furniture with instance ids set (>= 0).
        floor_lo, floor_hi: ``(2,)`` corners of the floor rectangle (inner faces of the
            walls), metres.
        wall_height: metres above the floor.
        source: generator description.
        meta: extra entries for ``Scene.meta``.
    """
    lo, hi = np.asarray(floor_lo, float), np.asarray(floor_hi, float)
    verts, faces, colors, labels, inst = [], [], [], [], []
    offset = 0

    def add(v, f, c, label, instance):
        nonlocal offset
        verts.append(np.asarray(v, float))
        faces.append(np.asarray(f, np.int64) + offset)
        colors.append(np.broadcast_to(np.asarray(c, np.uint8), (len(v), 3)))
        labels.append(np.full(len(v), label, np.int32))
        inst.append(np.full(len(v), instance, np.int32))
        offset += len(v)

    for mesh, label in _shell_parts(lo, hi, wall_height):
        add(mesh.vertices, mesh.faces, FLOOR_RGB if label == GLOBAL.id_of("floor") else WALL_RGB, label, -1)
    for p in pieces:
        if p.instance < 0:
            raise ValueRangeError(f"room {name!r}: piece {p.category!r} has no instance id")
        add(p.vertices, p.faces, p.colors, p.label, p.instance)
    info = {
        "floor": [lo.tolist(), hi.tolist()],
        "wall_height": float(wall_height),
        "footprints": [{"instance": p.instance, "footprint": p.footprint.tolist()} for p in pieces],
    }
    info.update(meta or {})
    return Scene(
        name=name,
        vertices=np.concatenate(verts),
        faces=np.concatenate(faces),
        colors=np.ascontiguousarray(np.concatenate(colors)),
        labels=np.concatenate(labels),
        instance_ids=np.concatenate(inst),
        objects=tuple(p.to_scene_object() for p in pieces),
        source=source,
        meta=info,
    )


# --------------------------------------------------------------------------- cluttered rooms
def cluttered_room(
    seed: int,
    *,
    extent: tuple[float, float] = (2.0, 7.0),
    margin: float = 1.0,
    caps: Mapping[str, int] = CLUTTER_CAPS,
    clearance: float = 0.1,
    min_objects: int = 2,
    tries_per_piece: int = 60,
    max_attempts: int = 50,
) -> Scene:
    """A DIMOS-style cluttered room, fully determined by ``seed``.

    Each side of the placement region is drawn from U(``extent``); the walls stand
    ``margin`` beyond it on every side, so no piece comes closer than ``margin`` to a wall
    (the floor measures extent + 2 margin per side). Per category a count in
    ``[0, caps[c]]`` is drawn; pieces are placed largest first at a uniform position and yaw
    whose oriented footprint lies in the region and keeps ``clearance`` from every placed
    footprint, with ``tries_per_piece`` tries before the piece is dropped. An attempt that
    places fewer than ``min_objects`` pieces is redrawn (region, counts and all), at most
    ``max_attempts`` times.

    Args:
        seed: any integer; the same seed gives the same room.
        extent: ``(low, high)`` side length range of the placement region, metres.
        margin: free band between the region and the walls, metres.
        caps: category -> maximum count.
        clearance: minimum gap between footprints, metres.

    Returns:
        Scene named ``cluttered_<seed>`` (see the module docstring for labels and meta).
    """
    if sum(caps.values()) < min_objects:
        raise ValueRangeError(f"cluttered_room: caps {dict(caps)} allow fewer than {min_objects} objects")
    rng = np.random.default_rng(seed)
    for _ in range(max_attempts):
        half = rng.uniform(*extent, size=2) / 2
        counts = {c: int(rng.integers(0, n + 1)) for c, n in caps.items()}
        if sum(counts.values()) < min_objects:
            continue
        candidates = [build_furniture(c, rng) for c, n in counts.items() for _ in range(n)]
        candidates.sort(key=lambda p: -_area(p.footprint))
        placed = _scatter(candidates, -half, half, clearance, tries_per_piece, rng)
        if len(placed) >= min_objects:
            break
    else:
        raise SSOMotionError(f"cluttered_room(seed={seed}): could not place {min_objects} pieces in {max_attempts} attempts")
    wall_height = float(rng.uniform(2.6, 3.0))
    meta = {"generator": "cluttered_room", "seed": int(seed), "placement_region": [(-half).tolist(), half.tolist()]}
    return furnished_room(
        f"cluttered_{seed}", placed, -half - margin, half + margin, wall_height,
        source=f"procedural:cluttered_room(seed={seed})", meta=meta,
    )


def _area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def _scatter(
    pieces: Sequence[Furniture], lo: np.ndarray, hi: np.ndarray, clearance: float, tries: int, rng: np.random.Generator
) -> list[Furniture]:
    """Rejection-sample a pose for each piece in turn; keep the ones that fit."""
    placed: list[Furniture] = []
    for piece in pieces:
        local = piece.footprint  # centred on the origin
        for _ in range(tries):
            yaw = float(rng.uniform(-math.pi, math.pi))
            corners = local @ rotation_2d(yaw).T
            c_lo, c_hi = lo - corners.min(0), hi - corners.max(0)
            if np.any(c_hi < c_lo):
                continue
            xy = rng.uniform(c_lo, c_hi)
            fp = corners + xy
            if _inside(fp, lo, hi) and not any(footprints_overlap(fp, q.footprint, clearance) for q in placed):
                placed.append(place(piece, xy[0], xy[1], yaw, instance=len(placed) + 1))
                break
    return placed


# --------------------------------------------------------------------------- the demo room
DEMO_FLOOR = ((-3.0, -2.5), (3.0, 2.5))
DEMO_WALL_HEIGHT = 2.7

#: A free standing spot next to the right-hand armchair of the living area, facing the same
#: way as the chair (toward the sofa): ``(x, y, heading_deg)``; heading = yaw of the body's
#: forward (+y) axis, 0 = facing world +y, counter-clockwise positive about +z.
DEMO_STAND_POSE = (-0.30, -0.25, 0.0)

_WOOD = dict(oak=WOODS[0], walnut=WOODS[1], cherry=WOODS[2], espresso=WOODS[3], birch=WOODS[4])
_FABRIC = dict(blue=FABRICS[0], sage=FABRICS[1], mustard=FABRICS[2], beige=FABRICS[5], teal=FABRICS[6])

#: (category, x, y, yaw_deg, dimension overrides, wood, fabric) of every demo piece.
_DEMO_LAYOUT: tuple[tuple[str, float, float, float, dict[str, float], str, str], ...] = (
    # living area (west): sofa against the north wall, coffee table, two armchairs, bookshelf
    ("sofa", -1.70, 2.01, 180.0, {"width": 2.0}, "espresso", "blue"),
    ("coffee_table", -1.70, 0.88, 0.0, {"width": 1.1, "depth": 0.6}, "cherry", "beige"),
    ("armchair", -2.25, -0.25, 0.0, {}, "espresso", "mustard"),
    ("armchair", -1.15, -0.25, 0.0, {}, "espresso", "mustard"),
    ("shelf", -2.81, -1.60, -90.0, {"height": 1.8, "width": 0.9, "depth": 0.34}, "walnut", "beige"),
    # sleeping corner (north-east): bed with its headboard on the north wall, cabinet on the east wall
    ("bed", 2.05, 1.40, 180.0, {"mattress_width": 1.6}, "oak", "teal"),
    ("cabinet", 2.73, -0.30, 90.0, {"width": 0.9, "height": 0.9}, "birch", "beige"),
    # dining (south-east): table with four chairs
    ("dining_table", 1.50, -1.35, 0.0, {"width": 1.4, "depth": 0.85}, "walnut", "beige"),
    ("chair", 1.15, -0.64, 180.0, {}, "walnut", "sage"),
    ("chair", 1.85, -0.64, 180.0, {}, "walnut", "sage"),
    ("chair", 1.15, -2.06, 0.0, {}, "walnut", "sage"),
    ("chair", 1.85, -2.06, 0.0, {}, "walnut", "sage"),
)


def demo_room() -> Scene:
    """The fixed, furnished 6 m x 5 m living room ``demo_room`` (no randomness).

    Living area in the west (sofa, coffee table, two armchairs, bookshelf), bed and
    cabinet in the north-east, a dining table with four chairs in the south-east, and a
    walkable strip about 1.5 m wide through the middle (x in [-0.7, 0.8]). See
    :data:`DEMO_STAND_POSE` for a free standing spot next to an armchair.
    """
    pieces = []
    for i, (cat, x, y, yaw_deg, dims, wood, fabric) in enumerate(_DEMO_LAYOUT, start=1):
        materials = Materials(wood=_WOOD[wood], fabric=_FABRIC[fabric], linen=LINENS[0], accent=FABRICS[4])
        piece = build_furniture(cat, None, dims=dims, materials=materials)
        pieces.append(place(piece, x, y, math.radians(yaw_deg), instance=i))
    lo, hi = DEMO_FLOOR
    return furnished_room(
        "demo_room", pieces, lo, hi, DEMO_WALL_HEIGHT, source="procedural:demo_room", meta={"generator": "demo_room"}
    )
