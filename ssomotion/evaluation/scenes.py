"""The scenes of the benchmark episodes: their recipes and what the episode samplers read
from them. A scene is referenced by a :class:`SceneSpec` (a recipe: a seeded cluttered
room, one piece of furniture alone in a room of its own, :func:`single_object_room`, the
demo room, or a scene file), never stored; :func:`build_scenes` builds each distinct scene
of some episodes once. The samplers of :mod:`ssomotion.evaluation.episodes` read from a
scene its floor bounds (:func:`_floor_bounds`, ``(2, 2)`` [lo, hi] xy, metres), its
annotated objects as :class:`Anchor` s (a ``(2, 3)`` box, metres, and for seats / beds the
``(x, y, z)`` centre of the seat / lie surface at its height and the ``(fx, fy)`` facing),
and, in a scene that annotates no seats, the seats and beds found in its SSO
(:func:`find_seats` -> :class:`SeatCandidate`, labels :data:`SEAT_LABELS` /
:data:`LIE_LABELS`). Yaws are in radians.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any, ClassVar, Iterable, Mapping, Sequence

import numpy as np

from ssomotion.errors import ValueRangeError
from ssomotion.occupancy.analysis import label_components
from ssomotion.scene.scene import Scene
from ssomotion.semantics.groups import SEAT_CLASSES
from ssomotion.semantics.vocab import GLOBAL


#: Global label names counted as seats / beds when seats are looked for in an SSO.
SEAT_LABELS: tuple[str, ...] = SEAT_CLASSES
LIE_LABELS: tuple[str, ...] = ("sofa", "bed")


# =========================================================================== scene recipes
@dataclass(frozen=True)
class SceneSpec:
    """A recipe for an episode's scene.

    Attributes:
        kind: ``cluttered_room`` (``seed``), ``single_object`` (``category``, ``seed``,
            ``yaw``, ``margin``), ``demo_room``, or ``file`` (``path``, ``format``).
        seed: room seed / furniture build seed.
        category: furniture category of a single-object room.
        yaw: the object's yaw in a single-object room, radians.
        margin: free floor around the object's footprint in a single-object room, metres.
        path, format: a scene file and its loader format (``auto`` detects it).
    """

    kind: str
    seed: int | None = None
    category: str | None = None
    yaw: float = 0.0
    margin: float = 3.0
    path: str | None = None
    format: str = "auto"

    KINDS: ClassVar[tuple[str, ...]] = ("cluttered_room", "single_object", "demo_room", "file")

    def __post_init__(self) -> None:
        if self.kind not in self.KINDS:
            raise ValueRangeError(f"scene spec kind must be one of {self.KINDS}, got {self.kind!r}")
        need = {"cluttered_room": ("seed",), "single_object": ("seed", "category"), "file": ("path",)}.get(self.kind, ())
        missing = [k for k in need if getattr(self, k) is None]
        if missing:
            raise ValueRangeError(f"scene spec {self.kind!r} needs {missing}")

    @property
    def name(self) -> str:
        """The name of the scene it builds."""
        if self.kind == "cluttered_room":
            return f"cluttered_{self.seed}"
        if self.kind == "single_object":
            return f"{self.category}_{self.seed}"
        if self.kind == "demo_room":
            return "demo_room"
        return Path(str(self.path)).stem

    def build(self) -> Scene:
        """Build (or load) the scene."""
        from ssomotion.scene import rooms

        if self.kind == "cluttered_room":
            return rooms.cluttered_room(int(self.seed))
        if self.kind == "demo_room":
            return rooms.demo_room()
        if self.kind == "single_object":
            return single_object_room(str(self.category), int(self.seed), self.yaw, self.margin)
        from ssomotion.scene.loaders import load_scene

        return load_scene(str(self.path), self.format)

    def to_json(self) -> dict[str, Any]:
        return {k: v for k, v in asdict(self).items() if v is not None}

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> "SceneSpec":
        return cls(**{f.name: d[f.name] for f in fields(cls) if f.name in d})


def single_object_room(category: str, seed: int, yaw: float = 0.0, margin: float = 3.0) -> Scene:
    """One piece of ``category`` (built from ``default_rng(seed)``) at the origin with ``yaw``,
    alone in a room whose walls stand ``margin`` metres beyond its footprint."""
    from ssomotion.scene.furniture import build_furniture, place
    from ssomotion.scene.rooms import DEMO_WALL_HEIGHT, furnished_room

    piece = place(build_furniture(category, np.random.default_rng(seed)), 0.0, 0.0, yaw, instance=1)
    half = np.abs(piece.footprint).max(0) + margin
    meta = {"generator": "single_object", "category": category, "seed": int(seed), "yaw": float(yaw)}
    return furnished_room(f"{category}_{seed}", [piece], -half, half, DEMO_WALL_HEIGHT,
                          source=f"procedural:single_object({category!r}, seed={seed}, yaw={yaw:.6f})", meta=meta)


def build_scenes(episodes: Iterable[Any]) -> dict[SceneSpec, Scene]:
    """Each distinct scene of ``episodes`` built once: ``{spec: Scene}``."""
    out: dict[SceneSpec, Scene] = {}
    for e in episodes:
        spec = getattr(e, "scene", None)
        if isinstance(spec, SceneSpec) and spec not in out:
            out[spec] = spec.build()
    return out


# =========================================================================== scene contents
def _floor_bounds(scene: Scene) -> np.ndarray:
    """``(2, 2)`` [lo, hi] xy of the floor (procedural meta, else the scene's bounds)."""
    if "floor" in scene.meta:
        return np.asarray(scene.meta["floor"], float)
    return np.asarray(scene.bounds, float)[:, :2]


@dataclass(frozen=True)
class Anchor:
    """Something to walk around or to sit on: a box and, for seats, a target surface.

    Attributes:
        instance: instance id (-1 when unknown).
        category: category / label name.
        bbox: ``(2, 3)`` bounds, metres.
        target: ``(x, y, z)`` seat / lie surface centre at its height, or None.
        facing: ``(fx, fy)`` or None.
    """

    instance: int
    category: str
    bbox: np.ndarray
    target: tuple[float, float, float] | None = None
    facing: tuple[float, float] | None = None


def object_anchors(scene: Scene, kind: str | None = None) -> list[Anchor]:
    """Anchors of a scene's annotated objects; with ``kind`` (``seat`` / ``lie``) only objects
    with such a surface, the target being the surface nearest the object's centre."""
    out = []
    for o in scene.objects:
        bbox = np.asarray(o.bbox, float)
        if kind is None:
            out.append(Anchor(o.instance, o.category, bbox))
            continue
        surfaces = [s for s in o.surfaces if s.get("kind") == kind]
        if not surfaces:
            continue
        c = bbox[:, :2].mean(0)
        centres = [np.asarray(s["polygon"], float).mean(0) for s in surfaces]
        k = int(np.argmin([np.linalg.norm(p - c) for p in centres]))
        s, p = surfaces[k], centres[k]
        vec = s.get("front" if kind == "seat" else "head")
        out.append(Anchor(o.instance, o.category, bbox, (round(float(p[0]), 6), round(float(p[1]), 6), round(float(s["height"]), 6)),
                          None if vec is None else (round(float(vec[0]), 6), round(float(vec[1]), 6))))
    return out


@dataclass(frozen=True)
class SeatCandidate:
    """A seat / bed found in an SSO.

    Attributes:
        label: global label name.
        target: ``(x, y, z)``: centre of the seat-height columns at the seat height, metres.
        bbox: ``(2, 3)`` bounds of the cluster, metres.
        num_voxels: cluster size.
    """

    label: str
    target: tuple[float, float, float]
    bbox: np.ndarray
    num_voxels: int


def find_seats(occ: Any, floor: float | None = None, labels: Sequence[str] = SEAT_LABELS, min_voxels: int = 40,
               seat_band: tuple[float, float] | None = None, tolerance: float = 0.045,
               min_share: float = 0.2) -> list[SeatCandidate]:
    """Seats and beds in a :class:`~ssomotion.occupancy.sso.SceneOccupancy`.

    Voxels of the ``labels`` classes are grouped into 26-connected clusters of one class
    (``min_voxels`` or more). Per cluster, the top of each (x, y) column is taken; the seat
    is the lowest plateau within ``seat_band`` above the floor: the lowest column-top height
    h such that at least ``min_share`` of the in-band columns lie within ``tolerance`` of it
    (arms, backs and pillows are higher, frames and rails narrower). The target is the
    centre of those columns at their mean top height. ``seat_band`` (m above the floor)
    defaults to the planner's (:attr:`~ssomotion.synthesis.config.SurfaceConfig.seat_band`),
    so an episode's seat is one the planner can sit on (this finder had 0.25-0.80 of its
    own; the gate rooms' episodes are the same with either).

    Args:
        occ: the scene occupancy.
        floor: floor height (default: the top of the floor layer that
            :func:`ssomotion.synthesis.navigation.floor_height` finds, the floor the
            planner and the viewer stand the body on; it was the median top of the
            ``floor`` voxels, the same in all 30 gate rooms and lower where a floor is more
            than one voxel thick).
    """
    if seat_band is None:
        from ssomotion.synthesis.config import SurfaceConfig

        seat_band = SurfaceConfig.seat_band
    vs = occ.voxel_size
    z_top = occ.min_bound[2] + (np.arange(int(occ.grid_size[2])) + 1) * vs  # top of each voxel layer
    if floor is None:  # the top of the floor's voxel layer, as the seat tops are voxel tops
        from ssomotion.synthesis.navigation import floor_height

        floor = floor_height(occ) + 0.5 * vs
    out = []
    for name in labels:
        if name not in GLOBAL.names:
            continue
        idx, ids, sizes = label_components(occ, GLOBAL.id_of(name), connectivity=3)
        for c in range(1, len(sizes)):
            ijk = idx[ids == c]
            if len(ijk) < min_voxels:
                continue
            cols, inv = np.unique(ijk[:, :2], axis=0, return_inverse=True)  # (C, 2) columns
            k_top = np.full(len(cols), -1)
            np.maximum.at(k_top, inv.reshape(-1), ijk[:, 2])
            ij, top = cols, z_top[k_top] - floor
            band = (top >= seat_band[0]) & (top <= seat_band[1])
            if not band.any():
                continue
            sel = None
            for h in np.unique(top[band]):  # ascending
                near = band & (np.abs(top - h) <= tolerance)
                if near.sum() >= min_share * band.sum():
                    sel = near
                    break
            if sel is None:
                continue
            h = float(top[sel].mean())
            xy = occ.cell_xy(ij[sel])
            lo = occ.min_bound + ijk.min(0) * vs
            hi = occ.min_bound + (ijk.max(0) + 1) * vs
            c_xy = xy.mean(0)
            out.append(SeatCandidate(name, (round(float(c_xy[0]), 6), round(float(c_xy[1]), 6), round(h + floor, 6)),
                                     np.stack([lo, hi]), int(len(ijk))))
    return out
