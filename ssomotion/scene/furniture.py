"""Procedural furniture built from closed primitives (boxes, cylinders), seeded and deterministic.

Every piece is built in its own frame — front = +y, centred on the origin (its footprint
rectangle's centre), standing on the floor z = 0 — and moved into a room with :func:`place`.
A piece carries its category, global label id, per-vertex colours and the support surfaces
a body can use (all in the piece's current frame, metres):

* ``{"kind": "seat", "height": h, "polygon": [[x, y], ...], "front": [fx, fy]}`` —
  chair, armchair, stool, sofa (one per seat cushion). ``front`` is the unit vector the
  sitter faces; ``polygon`` the sittable area (counter-clockwise).
* ``{"kind": "lie", "height": h, "polygon": [...], "head": [hx, hy]}`` — bed, sofa.
  ``head`` points toward the headboard / pillow end.
* ``{"kind": "top", "height": h, "polygon": [...], "front": [fx, fy]}`` — tables, desk,
  cabinet, shelf (the top board).

Yaw convention (shared with the rest of ssomotion): the yaw of the piece's front (+y) axis
about world +z, counter-clockwise positive; yaw 0 faces world +y, yaw +pi/2 faces world -x.

Dimensions live once per category in :data:`SPECS` (ranges in metres, sampled uniformly);
the builders only turn sampled dimensions into parts.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from functools import partial
from types import MappingProxyType, SimpleNamespace
from typing import TYPE_CHECKING, Any, Callable, Mapping, Sequence

import numpy as np

from ssomotion.body.heading import wrap_angle
from ssomotion.errors import ValueRangeError
from ssomotion.scene.primitives import Mesh, box_mesh, cylinder_mesh
from ssomotion.scene.scene import SceneObject
from ssomotion.semantics.vocab import GLOBAL

if TYPE_CHECKING:  # trimesh is imported where a Trimesh is made (its import costs 0.7 s)
    import trimesh

RGB = tuple[int, int, int]
Range = tuple[float, float]

# --------------------------------------------------------------------------- colours
#: Wood tones (light oak, walnut, cherry, espresso, birch, teak).
WOODS: tuple[RGB, ...] = ((196, 160, 116), (120, 82, 55), (150, 90, 60), (72, 52, 40), (214, 190, 150), (160, 110, 70))
#: Upholstery fabrics (slate blue, sage, mustard, terracotta, charcoal, beige, teal, burgundy, grey).
FABRICS: tuple[RGB, ...] = (
    (80, 105, 140), (125, 145, 110), (200, 160, 70), (180, 95, 70), (75, 78, 85),
    (200, 185, 160), (60, 120, 125), (125, 45, 55), (170, 172, 175),
)
#: Bed linen (white, cream, pale blue, pale grey).
LINENS: tuple[RGB, ...] = ((236, 234, 228), (240, 230, 210), (205, 218, 232), (215, 215, 215))
METAL: RGB = (150, 150, 155)


@dataclass(frozen=True)
class Materials:
    """Colours one piece is made of: ``wood`` (frames, legs), ``fabric`` (upholstery,
    blanket), ``linen`` (sheets, pillows), ``accent`` (a second fabric)."""

    wood: RGB
    fabric: RGB
    linen: RGB
    accent: RGB

    @classmethod
    def sample(cls, rng: np.random.Generator | None) -> "Materials":
        """Four palette draws from ``rng``; ``None`` gives the first entry of each palette."""
        pick = (lambda pal: pal[int(rng.integers(len(pal)))]) if rng is not None else (lambda pal: pal[0])
        return cls(pick(WOODS), pick(FABRICS), pick(LINENS), pick(FABRICS))


def shade(rgb: Sequence[int], factor: float) -> RGB:
    """``rgb`` scaled by ``factor`` and clipped to [0, 255]."""
    return tuple(int(np.clip(round(c * factor), 0, 255)) for c in rgb)  # type: ignore[return-value]


# --------------------------------------------------------------------------- primitives
@dataclass(frozen=True)
class Part:
    """One closed (watertight) primitive mesh and its colour."""

    mesh: Mesh
    rgb: RGB


def box(lo: Sequence[float], hi: Sequence[float], rgb: Sequence[int]) -> Part:
    """Axis-aligned box between corners ``lo`` and ``hi`` (3-vectors, metres)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    if np.any(hi - lo <= 0):
        raise ValueRangeError(f"box corners must be strictly ordered, got lo={lo.tolist()} hi={hi.tolist()}")
    return Part(box_mesh(np.stack([lo, hi])), tuple(rgb))


def cylinder(cx: float, cy: float, z0: float, z1: float, radius: float, rgb: Sequence[int], sections: int = 16) -> Part:
    """Vertical cylinder of ``radius`` around (cx, cy) from height ``z0`` to ``z1``."""
    return Part(cylinder_mesh(radius, z1 - z0, sections, center=(cx, cy, (z0 + z1) / 2)), tuple(rgb))


def corner_posts(hx: float, hy: float, z0: float, z1: float, size: float, rgb: Sequence[int], round_: bool = False) -> list[Part]:
    """Four legs whose outer faces touch the rectangle ``[-hx, hx] x [-hy, hy]``.

    ``size`` is the side of a square leg or the diameter of a round one.
    """
    out = []
    for sx in (-1, 1):
        for sy in (-1, 1):
            cx, cy = sx * (hx - size / 2), sy * (hy - size / 2)
            if round_:
                out.append(cylinder(cx, cy, z0, z1, size / 2, rgb))
            else:
                out.append(box([cx - size / 2, cy - size / 2, z0], [cx + size / 2, cy + size / 2, z1], rgb))
    return out


def rect(x0: float, y0: float, x1: float, y1: float) -> list[list[float]]:
    """Counter-clockwise corners of the axis-aligned rectangle ``[x0, x1] x [y0, y1]``."""
    return [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]


def surface(kind: str, height: float, polygon: list[list[float]], **directions: Sequence[float]) -> dict[str, Any]:
    """A support-surface annotation (see the module docstring); ``directions`` are 2-vectors."""
    out: dict[str, Any] = {"kind": kind, "height": float(height), "polygon": [[float(x), float(y)] for x, y in polygon]}
    out.update({k: [float(v[0]), float(v[1])] for k, v in directions.items()})
    return out


Built = tuple[list[Part], list[dict[str, Any]]]
Builder = Callable[[SimpleNamespace, Materials, np.random.Generator], Built]


# --------------------------------------------------------------------------- builders
def _chair(d: SimpleNamespace, m: Materials, rng: np.random.Generator) -> Built:
    """Four legs, a padded seat, two rear posts and a back panel."""
    hx, hy, sh = d.seat_width / 2, d.seat_depth / 2, d.seat_height
    seat_bottom = sh - d.seat_thickness
    parts = corner_posts(hx, hy, 0.0, seat_bottom, d.leg, m.wood)
    parts.append(box([-hx, -hy, seat_bottom], [hx, hy, sh], m.fabric))
    top = sh + d.back_height
    for sx in (-1, 1):
        x_out = sx * hx
        x_in = x_out - sx * d.leg
        parts.append(box([min(x_in, x_out), -hy, sh], [max(x_in, x_out), -hy + d.leg, top], m.wood))
    parts.append(box([-hx + d.leg, -hy, top - 0.5 * d.back_height], [hx - d.leg, -hy + d.back_thickness, top], m.wood))
    seat_y0 = -hy + max(d.leg, d.back_thickness)
    return parts, [surface("seat", sh, rect(-hx, seat_y0, hx, hy), front=(0, 1))]


def _stool(d: SimpleNamespace, m: Materials, rng: np.random.Generator) -> Built:
    """Round seat on four round legs with foot rungs; no back."""
    r, sh = d.seat_radius, d.seat_height
    seat_bottom = sh - d.seat_thickness
    a = r * 0.62  # leg-centre half spacing
    parts = corner_posts(a + d.leg / 2, a + d.leg / 2, 0.0, seat_bottom, d.leg, m.wood, round_=True)
    parts.append(cylinder(0.0, 0.0, seat_bottom, sh, r, m.fabric, sections=24))
    z = 0.35 * sh
    t = d.leg * 0.6
    for sx, sy in ((0, -1), (0, 1), (-1, 0), (1, 0)):
        if sx == 0:
            parts.append(box([-a, sy * a - t / 2, z], [a, sy * a + t / 2, z + t], m.wood))
        else:
            parts.append(box([sx * a - t / 2, -a, z + t], [sx * a + t / 2, a, z + 2 * t], m.wood))
    k = 8
    ring = [[0.8 * r * math.cos(2 * math.pi * i / k), 0.8 * r * math.sin(2 * math.pi * i / k)] for i in range(k)]
    return parts, [surface("seat", sh, ring, front=(0, 1))]


def _upholstered(d: SimpleNamespace, m: Materials, rng: np.random.Generator, lie: bool = False) -> Built:
    """Armchair / sofa: short legs, a base, two arms, a back, seat and back cushions.

    The number of seat cushions follows the inner width (about 0.6 m each); each cushion is
    one seat surface. With ``lie`` the whole cushion area is also a lying surface whose head
    end is the +x arm.
    """
    hx, hy, sh = d.width / 2, d.depth / 2, d.seat_height
    base_top = sh - d.cushion
    inner = hx - d.arm_width
    parts = corner_posts(hx - 0.04, hy - 0.04, 0.0, d.leg_height, 0.05, m.wood, round_=True)
    parts.append(box([-hx, -hy, d.leg_height], [hx, hy, base_top], m.fabric))
    arm_rgb = shade(m.fabric, 0.92)
    parts.append(box([-hx, -hy, base_top], [-inner, hy, sh + d.arm_height], arm_rgb))
    parts.append(box([inner, -hy, base_top], [hx, hy, sh + d.arm_height], arm_rgb))
    back_front = -hy + d.back_thickness
    parts.append(box([-inner, -hy, base_top], [inner, back_front, sh + d.back_height], arm_rgb))
    n = max(1, round(2 * inner / 0.6))
    edges = np.linspace(-inner, inner, n + 1)
    seat_y0 = back_front + d.back_cushion
    surfaces = []
    for i, (x0, x1) in enumerate(zip(edges[:-1], edges[1:])):
        cushion_rgb = shade(m.fabric, 1.07 - 0.05 * (i % 2))  # alternate tones show the seams
        parts.append(box([x0, back_front, base_top], [x1, hy, sh], cushion_rgb))
        parts.append(box([x0, back_front, sh], [x1, seat_y0, sh + d.back_height - 0.04], cushion_rgb))
        surfaces.append(surface("seat", sh, rect(x0, seat_y0, x1, hy), front=(0, 1)))
    if lie:
        surfaces.append(surface("lie", sh, rect(-inner, seat_y0, inner, hy), head=(1, 0)))
    return parts, surfaces


def _table(d: SimpleNamespace, m: Materials, rng: np.random.Generator, shelf: bool = False, pedestal: bool = False) -> Built:
    """Top board on four legs; ``shelf`` adds a low shelf (coffee table), ``pedestal`` a
    drawer unit under the +x end (desk)."""
    hx, hy, h = d.width / 2, d.depth / 2, d.height
    under = h - d.top_thickness
    parts = [box([-hx, -hy, under], [hx, hy, h], m.wood)]
    lx, ly = hx - d.inset, hy - d.inset
    parts += corner_posts(lx, ly, 0.0, under, d.leg, shade(m.wood, 0.85))
    if shelf:
        parts.append(box([-lx + d.leg, -ly + d.leg, 0.10], [lx - d.leg, ly - d.leg, 0.12], shade(m.wood, 0.9)))
    if pedestal:
        x0, x1 = lx - 0.42, lx - d.leg
        parts.append(box([x0, -ly, 0.02], [x1, ly, under], shade(m.wood, 0.9)))
        drawer_h = (under - 0.04) / 3
        for i in range(3):
            z0 = 0.03 + i * drawer_h
            parts.append(box([x0 + 0.01, ly, z0 + 0.005], [x1 - 0.01, ly + 0.015, z0 + drawer_h - 0.005], shade(m.wood, 1.1)))
    return parts, [surface("top", h, rect(-hx, -hy, hx, hy), front=(0, 1))]


def _bed(d: SimpleNamespace, m: Materials, rng: np.random.Generator) -> Built:
    """Frame on legs, mattress (sheet at the head, blanket at the foot), two pillows and a
    headboard at -y; the foot end faces +y."""
    mw, ml, top = d.mattress_width, d.mattress_length, d.mattress_top
    hx, hy = mw / 2 + d.frame_margin, ml / 2 + d.frame_margin
    frame_top = top - d.mattress_thickness
    parts = corner_posts(hx, hy, 0.0, d.leg_height, 0.07, shade(m.wood, 0.85))
    parts.append(box([-hx, -hy, d.leg_height], [hx, hy, frame_top], m.wood))
    seam = -ml / 2 + 0.4 * ml
    parts.append(box([-mw / 2, -ml / 2, frame_top], [mw / 2, seam, top], m.linen))
    parts.append(box([-mw / 2, seam, frame_top], [mw / 2, ml / 2, top], m.fabric))
    parts.append(box([-hx, -hy - d.headboard_thickness, 0.0], [hx, -hy, d.headboard_height], m.wood))
    pw = (mw - 0.15) / 2
    for x0 in (-mw / 2 + 0.05, 0.025):
        parts.append(box([x0, -ml / 2 + 0.05, top], [x0 + pw, -ml / 2 + 0.45, top + 0.12], shade(m.linen, 1.03)))
    return parts, [surface("lie", top, rect(-mw / 2, -ml / 2, mw / 2, ml / 2), head=(0, -1))]


def _cabinet(d: SimpleNamespace, m: Materials, rng: np.random.Generator) -> Built:
    """Closed carcass on a plinth with two doors and handles on the front (+y)."""
    hx, hy, h = d.width / 2, d.depth / 2, d.height
    front = hy - 0.02
    parts = [
        box([-hx + 0.03, -hy + 0.03, 0.0], [hx - 0.03, front - 0.03, d.plinth], shade(m.wood, 0.6)),
        box([-hx, -hy, d.plinth], [hx, front, h], m.wood),
    ]
    for x0, x1 in ((-hx + 0.01, -0.004), (0.004, hx - 0.01)):
        parts.append(box([x0, front, d.plinth + 0.01], [x1, hy, h - 0.01], shade(m.wood, 1.12)))
        hxc = 0.04 if x0 > 0 else -0.04
        parts.append(box([hxc - 0.01, hy, h - 0.25], [hxc + 0.01, hy + 0.02, h - 0.1], METAL))
    return parts, [surface("top", h, rect(-hx, -hy, hx, front), front=(0, 1))]


def _shelf(d: SimpleNamespace, m: Materials, rng: np.random.Generator) -> Built:
    """Open bookcase: sides, top, bottom, back, evenly spaced boards and rows of books."""
    hx, hy, h, b = d.width / 2, d.depth / 2, d.height, d.board
    parts = [
        box([-hx, -hy, 0.0], [-hx + b, hy, h], m.wood),
        box([hx - b, -hy, 0.0], [hx, hy, h], m.wood),
        box([-hx + b, -hy, h - b], [hx - b, hy, h], m.wood),
        box([-hx + b, -hy, 0.0], [hx - b, -hy + 0.01, h - b], shade(m.wood, 0.8)),
    ]
    levels = max(2, round((h - 0.1) / 0.35))
    boards = np.linspace(0.05, h - b, levels + 1)[:-1]
    gap = boards[1] - boards[0] - b if levels > 1 else h - b - boards[0]
    for z in boards:
        parts.append(box([-hx + b, -hy + 0.01, z], [hx - b, hy, z + b], m.wood))
        parts += _books(rng, -hx + b, hx - b, -hy + 0.01, hy, z + b, gap)
    return parts, [surface("top", h, rect(-hx, -hy, hx, hy), front=(0, 1))]


def _books(rng: np.random.Generator, x0: float, x1: float, y0: float, y1: float, z: float, gap: float) -> list[Part]:
    """A row of books standing on a board at height ``z`` between ``x0`` and ``x1``,
    filling a random share of the width; each book fits under ``gap``."""
    out, x = [], x0 + 0.01
    end = x0 + (x1 - x0) * rng.uniform(0.3, 0.9)
    palette = FABRICS + LINENS
    while x < end:
        w = rng.uniform(0.02, 0.05)
        bh = rng.uniform(0.6, 0.9) * min(gap - 0.02, 0.32)
        depth = rng.uniform(0.6, 0.9) * (y1 - y0)
        rgb = shade(palette[int(rng.integers(len(palette)))], rng.uniform(0.7, 1.0))
        if x + w > x1 - 0.005:
            break
        out.append(box([x, y1 - 0.01 - depth, z], [x + w, y1 - 0.01, z + bh], rgb))
        x += w + 0.002
    return out


# --------------------------------------------------------------------------- table of specs
@dataclass(frozen=True)
class FurnitureSpec:
    """How one category is made.

    Attributes:
        category: category name (``chair``, ``dining_table``, ...).
        label_name: name of its class in the global vocabulary.
        dims: dimension name -> ``(low, high)`` range in metres (sampled in this order).
        build: ``build(dims, materials, rng) -> (parts, surfaces)`` in the piece's frame.
    """

    category: str
    label_name: str
    dims: Mapping[str, Range]
    build: Builder

    @property
    def label(self) -> int:
        return GLOBAL.id_of(self.label_name)

    def sample(self, rng: np.random.Generator | None, overrides: Mapping[str, float] | None = None) -> dict[str, float]:
        """Draw every dimension from its range (``rng=None``: the middle of the range),
        then apply ``overrides`` (which must name known dimensions)."""
        overrides = dict(overrides or {})
        unknown = sorted(set(overrides) - set(self.dims))
        if unknown:
            raise ValueRangeError(f"{self.category}: unknown dimension(s) {unknown}; expected some of {list(self.dims)}")
        out = {}
        for name, (lo, hi) in self.dims.items():
            out[name] = float(rng.uniform(lo, hi)) if rng is not None else (lo + hi) / 2
        out.update({k: float(v) for k, v in overrides.items()})
        return out


def _spec(category: str, label_name: str, build: Builder, **dims: Range) -> FurnitureSpec:
    return FurnitureSpec(category, label_name, MappingProxyType(dims), build)


_UPHOLSTERY = dict(cushion=(0.10, 0.14), leg_height=(0.06, 0.12))
_TABLE_PARTS = dict(top_thickness=(0.03, 0.05), leg=(0.045, 0.07), inset=(0.03, 0.08))

#: Every category: label, dimension ranges (metres) and builder. Heights are of the top of
#: the seat / mattress / board.
SPECS: Mapping[str, FurnitureSpec] = MappingProxyType({s.category: s for s in (
    _spec("chair", "chair", _chair, seat_height=(0.42, 0.48), seat_width=(0.42, 0.50), seat_depth=(0.42, 0.50),
          seat_thickness=(0.04, 0.07), back_height=(0.38, 0.50), back_thickness=(0.02, 0.035), leg=(0.03, 0.045)),
    _spec("armchair", "chair", _upholstered, seat_height=(0.40, 0.44), width=(0.78, 0.92), depth=(0.78, 0.90),
          arm_width=(0.12, 0.17), arm_height=(0.18, 0.25), back_height=(0.36, 0.46), back_thickness=(0.12, 0.18),
          back_cushion=(0.08, 0.12), **_UPHOLSTERY),
    _spec("stool", "stool", _stool, seat_height=(0.45, 0.70), seat_radius=(0.16, 0.20), seat_thickness=(0.03, 0.05),
          leg=(0.025, 0.035)),
    _spec("sofa", "sofa", partial(_upholstered, lie=True), seat_height=(0.40, 0.45), width=(1.80, 2.20),
          depth=(0.85, 0.98), arm_width=(0.14, 0.22), arm_height=(0.16, 0.24), back_height=(0.38, 0.48),
          back_thickness=(0.15, 0.22), back_cushion=(0.10, 0.15), **_UPHOLSTERY),
    _spec("bed", "bed", _bed, mattress_top=(0.45, 0.60), mattress_width=(1.40, 1.80), mattress_length=(2.0, 2.0),
          mattress_thickness=(0.18, 0.25), frame_margin=(0.03, 0.06), leg_height=(0.06, 0.12),
          headboard_height=(0.90, 1.20), headboard_thickness=(0.05, 0.08)),
    _spec("dining_table", "table", _table, height=(0.72, 0.76), width=(1.20, 1.80), depth=(0.80, 0.95), **_TABLE_PARTS),
    _spec("coffee_table", "table", partial(_table, shelf=True), height=(0.40, 0.50), width=(0.90, 1.30),
          depth=(0.50, 0.70), **_TABLE_PARTS),
    _spec("desk", "desk", partial(_table, pedestal=True), height=(0.72, 0.76), width=(1.10, 1.60),
          depth=(0.55, 0.75), **_TABLE_PARTS),
    _spec("cabinet", "cabinet", _cabinet, height=(0.80, 1.20), width=(0.60, 1.20), depth=(0.40, 0.55),
          plinth=(0.05, 0.10)),
    _spec("shelf", "shelves", _shelf, height=(1.20, 2.00), width=(0.60, 1.20), depth=(0.28, 0.40),
          board=(0.018, 0.03)),
)})

CATEGORIES: tuple[str, ...] = tuple(SPECS)
#: Categories with a seat surface.
SEATING: tuple[str, ...] = ("chair", "armchair", "stool", "sofa")


# --------------------------------------------------------------------------- the piece
@dataclass(frozen=True)
class Furniture:
    """One furniture piece: a coloured triangle mesh of closed parts plus its annotations.

    Attributes:
        category: key of :data:`SPECS`.
        label: global label id of every vertex.
        vertices: ``(V, 3) float64``, metres, current frame (world once placed).
        faces: ``(F, 3) int64``.
        colors: ``(V, 3) uint8`` RGB.
        part_of: ``(V,) int32`` index of the closed primitive each vertex belongs to.
        surfaces: support surfaces in the current frame (see the module docstring).
        footprint: ``(4, 2) float64`` oriented rectangle enclosing the piece seen from
            above, counter-clockwise, current frame.
        position: ``(x, y)`` of the footprint centre, metres.
        yaw: yaw of the front (+y) axis, radians (see the module docstring).
        instance: instance id in a scene, -1 while unplaced.
        dims: the dimensions it was built with (metres).
    """

    category: str
    label: int
    vertices: np.ndarray
    faces: np.ndarray
    colors: np.ndarray
    part_of: np.ndarray
    surfaces: tuple[dict[str, Any], ...]
    footprint: np.ndarray
    position: tuple[float, float] = (0.0, 0.0)
    yaw: float = 0.0
    instance: int = -1
    dims: Mapping[str, float] = field(default_factory=dict)

    @property
    def bbox(self) -> np.ndarray:
        """``(2, 3)`` axis-aligned bounds [min, max] of the vertices, metres."""
        return np.stack([self.vertices.min(0), self.vertices.max(0)])

    @property
    def height(self) -> float:
        """Top of the piece above the floor, metres."""
        return float(self.vertices[:, 2].max())

    def surfaces_of(self, kind: str) -> list[dict[str, Any]]:
        return [s for s in self.surfaces if s["kind"] == kind]

    def to_trimesh(self) -> trimesh.Trimesh:
        import trimesh

        rgba = np.concatenate([self.colors, np.full((len(self.colors), 1), 255, np.uint8)], axis=1)
        return trimesh.Trimesh(self.vertices, self.faces, vertex_colors=rgba, process=False)

    def to_scene_object(self) -> SceneObject:
        return SceneObject(self.instance, self.category, self.label, self.bbox, float(self.yaw), self.surfaces)


def build_furniture(
    category: str,
    rng: np.random.Generator | None = None,
    *,
    dims: Mapping[str, float] | None = None,
    materials: Materials | None = None,
) -> Furniture:
    """Build one piece of ``category`` in its own frame (front +y, footprint centred on the
    origin, standing on z = 0).

    Args:
        category: one of :data:`CATEGORIES`.
        rng: source of the dimension, colour and detail draws; ``None`` gives mid-range
            dimensions, the first palette colours and fixed details (fully deterministic).
        dims: dimension overrides (names from the category's :data:`SPECS` entry).
        materials: colour overrides (otherwise drawn from ``rng``; drawn in any case so the
            rest of the sequence does not depend on it).
    """
    spec = SPECS.get(category)
    if spec is None:
        raise ValueRangeError(f"unknown furniture category {category!r}; expected one of {list(CATEGORIES)}")
    sampled = spec.sample(rng, dims)
    drawn = Materials.sample(rng)
    detail_rng = rng if rng is not None else np.random.default_rng(0)
    parts, surfaces = spec.build(SimpleNamespace(**sampled), materials or drawn, detail_rng)
    return _assemble(spec, parts, surfaces, sampled)


def _assemble(spec: FurnitureSpec, parts: list[Part], surfaces: list[dict[str, Any]], dims: dict[str, float]) -> Furniture:
    """Concatenate ``parts`` and recentre so the footprint's centre is the origin."""
    verts, faces, colors, part_of, offset = [], [], [], [], 0
    for i, p in enumerate(parts):
        v = np.asarray(p.mesh.vertices, float)
        verts.append(v)
        faces.append(np.asarray(p.mesh.faces, np.int64) + offset)
        colors.append(np.tile(np.asarray(p.rgb, np.uint8), (len(v), 1)))
        part_of.append(np.full(len(v), i, np.int32))
        offset += len(v)
    v = np.concatenate(verts)
    lo, hi = v[:, :2].min(0), v[:, :2].max(0)
    centre = (lo + hi) / 2
    piece = Furniture(
        category=spec.category,
        label=spec.label,
        vertices=v,
        faces=np.concatenate(faces),
        colors=np.concatenate(colors),
        part_of=np.concatenate(part_of),
        surfaces=tuple(surfaces),
        footprint=np.asarray(rect(lo[0], lo[1], hi[0], hi[1]), float),
        dims=MappingProxyType(dict(dims)),
    )
    return _rigid(piece, -centre, 0.0, keep_pose=True)


# --------------------------------------------------------------------------- placement
def rotation_2d(yaw: float) -> np.ndarray:
    """``(2, 2)`` counter-clockwise rotation by ``yaw`` radians."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


def place(piece: Furniture, x: float, y: float, yaw: float, instance: int | None = None) -> Furniture:
    """Rotate ``piece`` by ``yaw`` (radians, counter-clockwise about +z through the origin)
    and move it by ``(x, y)``; a freshly built piece ends up centred at (x, y) with its
    front facing ``(-sin yaw, cos yaw)``. Vertices, surfaces (polygons and direction
    vectors), footprint and pose move together. ``instance`` sets the instance id."""
    moved = _rigid(piece, np.array([x, y], float), float(yaw))
    return moved if instance is None else dataclasses.replace(moved, instance=int(instance))


def _rigid(piece: Furniture, t: np.ndarray, yaw: float, keep_pose: bool = False) -> Furniture:
    """Apply ``p -> R(yaw) p + t`` in the xy plane to every geometric field of ``piece``."""
    r = rotation_2d(yaw)
    v = piece.vertices.copy()
    v[:, :2] = v[:, :2] @ r.T + t
    pos = (0.0, 0.0) if keep_pose else tuple(float(c) for c in r @ np.asarray(piece.position) + t)
    return dataclasses.replace(
        piece,
        vertices=v,
        footprint=piece.footprint @ r.T + t,
        surfaces=tuple(transform_surface(s, r, t) for s in piece.surfaces),
        position=pos,
        yaw=0.0 if keep_pose else wrap_angle(piece.yaw + yaw),
    )


#: Surface keys holding points (moved) and unit vectors (rotated only).
_POINT_KEYS = ("polygon",)
_VECTOR_KEYS = ("front", "head")


def transform_surface(s: dict[str, Any], r: np.ndarray, t: np.ndarray) -> dict[str, Any]:
    """Surface ``s`` under ``p -> r p + t``; heights are unchanged."""
    out = dict(s)
    for k in _POINT_KEYS:
        if k in s:
            out[k] = np.round(np.asarray(s[k], float) @ r.T + t, 12).tolist()
    for k in _VECTOR_KEYS:
        if k in s:
            out[k] = np.round(r @ np.asarray(s[k], float), 12).tolist()  # no 1e-17 noise in the JSON
    return out
