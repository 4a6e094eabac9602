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
from typing import Any, ClassVar, Iterable, Mapping

import numpy as np

from ssomotion.errors import SSOMotionError, ValueRangeError
from ssomotion.scene.scene import Scene
from ssomotion.semantics.groups import LIE_CLASSES, SEAT_CLASSES


#: Global label names counted as seats / beds when seats are looked for in an SSO.
SEAT_LABELS: tuple[str, ...] = SEAT_CLASSES
LIE_LABELS: tuple[str, ...] = LIE_CLASSES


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
    """A seat / bed found in an SSO: the planner's object and the surface it uses.

    Attributes:
        label: global label name.
        instance: the planner's instance id of the object (its SSO component).
        target: ``(x, y, z)``: centroid of the surface at its height, metres.
        facing: ``(fx, fy)``: the way the planner sits (``front``) or toward the head end
            of a lying surface (``head``), as it judges them in the SSO.
        polygon: ``((x, y), ...)`` the surface's outline, metres.
        bbox: ``(2, 3)`` bounds of the object's voxels, metres.
    """

    label: str
    instance: int
    target: tuple[float, float, float]
    facing: tuple[float, float]
    polygon: tuple[tuple[float, float], ...]
    bbox: np.ndarray


def find_seats(occ: Any, action: str = "sit", floor: float | None = None) -> list[SeatCandidate]:
    """What one can ``action`` (``sit`` / ``lie``) on in a
    :class:`~ssomotion.occupancy.sso.SceneOccupancy`, found the planner's way: its objects
    (:func:`~ssomotion.synthesis.objects.objects_from_occupancy`, one per connected component
    of a label) of the seat classes (:data:`SEAT_LABELS`; :data:`LIE_LABELS` to lie on), each
    with the surface the planner would use on it
    (:func:`~ssomotion.synthesis.surfaces.choose_surface`: the flat top in its seat band, a
    strip along a bed's edge to sit on). Objects the planner finds nothing on are left out.

    This was a finder of its own (the lowest plateau of each cluster's column tops), whose
    seat could differ from the one the planner then sat on; an episode's target is now the
    planner's surface.

    Args:
        floor: floor height, metres (default: the planner's,
            :func:`ssomotion.synthesis.navigation.floor_height`).
    """
    from ssomotion.synthesis.config import TargetConfig
    from ssomotion.synthesis.navigation import floor_height
    from ssomotion.synthesis.objects import objects_from_occupancy
    from ssomotion.synthesis.surfaces import choose_surface, polygon_frame

    labels = {"sit": SEAT_LABELS, "lie": LIE_LABELS}.get(action)
    if labels is None:
        raise ValueRangeError(f"seats are found to sit or lie on, not {action!r}")
    floor = floor_height(occ) if floor is None else float(floor)
    config = TargetConfig()
    out = []
    for obj in objects_from_occupancy(occ):
        if obj.category not in labels:
            continue
        try:
            surface = choose_surface(obj, action, occ, floor, None, config.bed_edge_depth, config.surfaces)
        except SSOMotionError:
            continue
        poly, centre, _ = polygon_frame(surface)
        vec = surface["front" if action == "sit" else "head"]
        out.append(SeatCandidate(obj.category, obj.instance,
                                 (round(float(centre[0]), 6), round(float(centre[1]), 6), round(float(surface["height"]), 6)),
                                 (round(float(vec[0]), 6), round(float(vec[1]), 6)),
                                 tuple((float(x), float(y)) for x, y in poly), np.asarray(obj.bbox, float)))
    return out
