"""Benchmark episodes: seeded, deterministic, versioned, saved as JSON.

Four tasks, each a frozen dataclass per episode:

* :class:`LocomotionEpisode` ("scene navigation", after DIMOS): in cluttered rooms
  (:func:`~ssomotion.scene.rooms.cluttered_room`), a start and a goal on opposite halves of
  a randomly chosen object: the object's box grown by ``crop_margin`` is cut in two by a
  random line through its centre and each point is drawn uniformly from the walkable floor
  of one half (DIMOS ``sample_navmesh``; there on the loose navmesh, agent radius 0.2 m;
  here 0.25 m from the rooms' exact geometry, see :class:`LocomotionConfig`).
  We also ask 1.5-4 m between them and that both lie in one connected walkable region.
  The start heading faces the goal, plus uniform noise.
* :class:`InteractionEpisode` (sit / lie, after DIMOS's 10 ShapeNet objects): 10 procedural
  seats / beds, each alone in a room of its own, with an approach start 1.5-2.5 m away on
  walkable floor, facing the object plus noise.
* :class:`PredictionEpisode`: a window of the held-out scene-paired corpus; given the scene
  and the first frame(s), predict the next 30 frames.
* any user scene (:func:`scene_episodes`): goals on its walkable map, seats from its SSO.

Scenes are referenced by a :class:`SceneSpec` (a recipe), never stored. An
:class:`EpisodeSet` carries :data:`BENCHMARK_VERSION` and a SHA-256 digest of its
canonical JSON; loading checks it, so an edited list is caught.

Headings follow the rest of ssomotion: radians, the yaw of the body's forward (+y) axis
about +z, 0 = facing world +y, counter-clockwise positive.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any, Callable, ClassVar, Iterable, Mapping, Sequence

import numpy as np
from scipy import ndimage

from ssomotion.body.heading import heading_towards, wrap_angle
from ssomotion.errors import InputFileError, SSOMotionError, ValueRangeError
from ssomotion.evaluation.metrics import as_walkable
from ssomotion.io import save_json
from ssomotion.model.config import NUM_FRAMES
from ssomotion.scene.scene import Scene
from ssomotion.semantics.groups import SEAT_CLASSES
from ssomotion.semantics.vocab import GLOBAL
from ssomotion.synthesis.surfaces import surface_kind

#: Bump whenever a generator, its defaults or the scenes it builds change.
BENCHMARK_VERSION = "ssomotion-bench-1"

TASKS: tuple[str, ...] = ("locomotion", "sit", "lie", "prediction")

#: Room seeds of the locomotion benchmark (5 rooms, as DIMOS's 5 test scenes); far from the
#: small seeds other parts of ssomotion use for training rooms.
LOCOMOTION_ROOM_SEEDS: tuple[int, ...] = (90_000, 90_001, 90_002, 90_003, 90_004)

#: (category, build seed) of the 10 sit objects (DIMOS: 3 armchairs, 3 straight chairs,
#: 3 sofas, 1 L-sofa; we have no L-sofa, a stool takes its place).
SIT_OBJECTS: tuple[tuple[str, int], ...] = (
    ("armchair", 1), ("armchair", 2), ("armchair", 3), ("chair", 1), ("chair", 2), ("chair", 3),
    ("sofa", 1), ("sofa", 2), ("sofa", 3), ("stool", 1),
)  # fmt: skip
#: (category, build seed) of the 10 lie objects: beds and sofas (the pieces with a lie surface).
LIE_OBJECTS: tuple[tuple[str, int], ...] = tuple(("bed", s) for s in range(1, 6)) + tuple(("sofa", s) for s in range(1, 6))

#: Global label names counted as seats / beds when seats are looked for in an SSO.
SEAT_LABELS: tuple[str, ...] = SEAT_CLASSES
LIE_LABELS: tuple[str, ...] = ("sofa", "bed")


# =========================================================================== scenes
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


# =========================================================================== walkable floor
WalkableFn = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True, eq=False)
class FootprintWalkable:
    """Walkable floor of a procedural room from its exact geometry (``Scene.meta``): inside
    the floor rectangle at least ``radius`` from the walls, and farther than ``radius`` from
    every furniture footprint. Used to draw the procedural benchmark's episodes, so they do
    not change with the navigation code. ``__call__(xy (N, 2)) -> (N,) bool``."""

    floor: np.ndarray  # (2, 2) [lo, hi]
    footprints: tuple[np.ndarray, ...]  # each (k, 2), convex
    radius: float

    @classmethod
    def of(cls, scene: Scene, radius: float) -> "FootprintWalkable":
        if "floor" not in scene.meta or "footprints" not in scene.meta:
            raise ValueRangeError(f"scene {scene.name!r} is not a procedural room (no floor / footprints in its meta)")
        fps = tuple(np.asarray(f["footprint"], float) for f in scene.meta["footprints"])
        return cls(np.asarray(scene.meta["floor"], float), fps, float(radius))

    def __call__(self, xy: np.ndarray) -> np.ndarray:
        p = np.asarray(xy, float).reshape(-1, 2)
        lo, hi = self.floor
        ok = np.all((p >= lo + self.radius) & (p <= hi - self.radius), axis=1)
        for poly in self.footprints:
            ok &= polygon_signed_distance(p, poly) > self.radius
        return ok


def polygon_signed_distance(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """``(N,)`` signed distance (metres, negative inside) from ``points (N, 2)`` to the convex
    polygon ``poly (k, 2)`` (either winding)."""
    p = np.asarray(points, float)
    a = np.asarray(poly, float)
    b = np.roll(a, -1, axis=0)
    ab = b - a  # (k, 2)
    t = np.clip(np.einsum("nkd,kd->nk", p[:, None] - a, ab) / np.einsum("kd,kd->k", ab, ab), 0.0, 1.0)
    closest = a + t[..., None] * ab  # (n, k, 2)
    dist = np.linalg.norm(p[:, None] - closest, axis=-1).min(axis=1)
    cross = ab[:, 0] * (p[:, None, 1] - a[:, 1]) - ab[:, 1] * (p[:, None, 0] - a[:, 0])  # (n, k)
    inside = np.all(cross >= 0, axis=1) | np.all(cross <= 0, axis=1)
    return np.where(inside, -dist, dist)


@dataclass(frozen=True, eq=False)
class WalkableRaster:
    """A walkable predicate rasterised on a grid, with its connected regions.

    Attributes:
        mask: ``(nx, ny) bool``, cell (i, j) centred at ``origin + (i, j) * cell``.
        regions: ``(nx, ny) int32`` connected-region id (0 = not walkable; 4-connectivity).
        origin: ``(2,)`` centre of cell (0, 0), metres.
        cell: cell size, metres.
    """

    mask: np.ndarray
    regions: np.ndarray
    origin: np.ndarray
    cell: float

    @classmethod
    def of(cls, is_walkable: WalkableFn, lo: Sequence[float], hi: Sequence[float], cell: float = 0.05) -> "WalkableRaster":
        """Rasterise ``is_walkable`` (a predicate or an object with ``is_walkable``) over the
        box ``[lo, hi]`` (``(2,)`` each, metres)."""
        is_walkable = as_walkable(is_walkable)
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        n = np.maximum(np.ceil((hi - lo) / cell).astype(int), 1)
        origin = lo + cell / 2
        ii, jj = np.meshgrid(np.arange(n[0]), np.arange(n[1]), indexing="ij")
        xy = origin + np.stack([ii, jj], -1).reshape(-1, 2) * cell
        mask = np.asarray(is_walkable(xy), bool).reshape(n[0], n[1])
        regions, _ = ndimage.label(mask)
        return cls(mask, regions.astype(np.int32), origin, float(cell))

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """``(xmin, xmax, ymin, ymax)`` of the cells' outer edges (for ``imshow``)."""
        lo = self.origin - self.cell / 2
        hi = lo + np.array(self.mask.shape) * self.cell
        return (float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]))

    def region_of(self, xy: np.ndarray) -> np.ndarray:
        """``(N,) int32`` region id of points ``(N, 2)`` (0 outside the grid or not walkable)."""
        ij = np.round((np.asarray(xy, float).reshape(-1, 2) - self.origin) / self.cell).astype(int)
        ok = np.all((ij >= 0) & (ij < np.array(self.mask.shape)), axis=1)
        out = np.zeros(len(ij), np.int32)
        out[ok] = self.regions[ij[ok, 0], ij[ok, 1]]
        return out

    def largest_region(self) -> int:
        counts = np.bincount(self.regions.ravel())
        counts[0] = 0
        return int(counts.argmax()) if counts.sum() else 0


def _sample_where(rng: np.random.Generator, lo: np.ndarray, hi: np.ndarray, ok: Callable[[np.ndarray], np.ndarray],
                  batch: int = 256, tries: int = 20) -> np.ndarray | None:
    """One point drawn uniformly from ``{p in [lo, hi] : ok(p)}`` by rejection, or None."""
    for _ in range(tries):
        p = rng.uniform(lo, hi, size=(batch, 2))
        good = np.flatnonzero(ok(p))
        if len(good):
            return p[good[0]]
    return None


def _xy(p: Sequence[float]) -> tuple[float, float]:
    return (round(float(p[0]), 6), round(float(p[1]), 6))


# =========================================================================== episodes
@dataclass(frozen=True)
class LocomotionEpisode:
    """Walk from ``start`` to ``goal``.

    Attributes:
        id: unique episode id.
        scene: the scene recipe.
        start: ``(x, y)`` start pelvis floor position, metres.
        heading: start heading, radians.
        goal: ``(x, y)`` goal, metres.
        around: instance id of the object the pair straddles (-1: none).
    """

    id: str
    scene: SceneSpec
    start: tuple[float, float]
    heading: float
    goal: tuple[float, float]
    around: int = -1

    task: ClassVar[str] = "locomotion"

    @property
    def distance(self) -> float:
        """Straight-line start-goal distance, metres."""
        return float(np.hypot(self.goal[0] - self.start[0], self.goal[1] - self.start[1]))


@dataclass(frozen=True)
class InteractionEpisode:
    """Approach an object from ``start`` and sit or lie on it.

    Attributes:
        id: unique episode id.
        scene: the scene recipe.
        action: ``sit`` or ``lie``.
        instance: instance id of the object (-1 when it comes from an SSO without instances).
        category: the object's category / label name.
        target: ``(x, y, z)``: centre of the seat / lie surface at its height, metres (the
            penetration metric uses the object's own mesh; ``goal_dist`` this point).
        facing: ``(fx, fy)`` unit vector: the way a sitter faces (sit) or toward the head end
            (lie); ``None`` when unknown (SSO seats).
        start: ``(x, y)`` start pelvis floor position, metres.
        heading: start heading, radians.
        polygon: ``((x, y), ...)`` the seat / lie surface's outline, metres, when the scene
            itself does not annotate it (a PROX file written from a procedural room), else None.
    """

    id: str
    scene: SceneSpec
    action: str
    instance: int
    category: str
    target: tuple[float, float, float]
    facing: tuple[float, float] | None
    start: tuple[float, float]
    heading: float
    polygon: tuple[tuple[float, float], ...] | None = None

    task: ClassVar[str] = "interaction"

    def __post_init__(self) -> None:
        if self.action not in ("sit", "lie"):
            raise ValueRangeError(f"interaction episode {self.id!r}: action must be 'sit' or 'lie', got {self.action!r}")


@dataclass(frozen=True)
class PredictionEpisode:
    """Predict ``horizon`` frames of window ``index`` of a corpus split from its first
    ``history`` frame(s) and its scene; the goal is the window's last ground-truth pelvis.

    Attributes:
        id: unique episode id.
        corpus_dir: the corpus folder (``ssomotion.data.dataset.MotionCorpus``).
        split: the corpus split (held out: ``test``).
        index: the window's index in that split.
        history: frames given as history (official: the first frame).
        horizon: frames to predict (official: 30).
    """

    id: str
    corpus_dir: str
    split: str
    index: int
    history: int = 1
    horizon: int = NUM_FRAMES

    task: ClassVar[str] = "prediction"


EPISODE_TYPES: Mapping[str, type] = {
    "locomotion": LocomotionEpisode, "sit": InteractionEpisode, "lie": InteractionEpisode, "prediction": PredictionEpisode,
}


def episode_to_json(e: Any) -> dict[str, Any]:
    """A JSON-ready dict of an episode (scene as its spec dict, tuples as lists)."""
    d = asdict(e)
    if d.get("polygon", 0) is None:
        del d["polygon"]  # episodes without one keep their JSON (and digests) of before
    if "scene" in d:
        d["scene"] = e.scene.to_json()
    return d


def episode_from_json(task: str, d: Mapping[str, Any]) -> Any:
    """Inverse of :func:`episode_to_json` for an episode of ``task``."""
    cls = EPISODE_TYPES.get(task)
    if cls is None:
        raise ValueRangeError(f"unknown episode task {task!r}; expected one of {list(EPISODE_TYPES)}")
    kw: dict[str, Any] = {}
    for f in fields(cls):
        if f.name not in d:
            continue
        v = d[f.name]
        if f.name == "scene":
            v = SceneSpec.from_json(v)
        elif isinstance(v, list):
            v = tuple(tuple(x) if isinstance(x, list) else x for x in v)
        kw[f.name] = v
    return cls(**kw)


@dataclass(frozen=True)
class EpisodeSet:
    """An ordered list of episodes of one task, with the generator's parameters.

    Attributes:
        task: one of :data:`TASKS`.
        episodes: the episodes.
        params: the generator and its arguments (recorded for the record only).
        version: :data:`BENCHMARK_VERSION` it was made with.
    """

    task: str
    episodes: tuple[Any, ...]
    params: Mapping[str, Any] = field(default_factory=dict)
    version: str = BENCHMARK_VERSION

    def __post_init__(self) -> None:
        if self.task not in TASKS:
            raise ValueRangeError(f"episode set task must be one of {TASKS}, got {self.task!r}")
        ids = [e.id for e in self.episodes]
        if len(set(ids)) != len(ids):
            raise ValueRangeError(f"{self.task} episode set: duplicate episode ids")

    def __len__(self) -> int:
        return len(self.episodes)

    def __iter__(self):
        return iter(self.episodes)

    @property
    def digest(self) -> str:
        """SHA-256 (hex, first 16 digits) of the canonical JSON of version, task and episodes."""
        body = {"version": self.version, "task": self.task, "episodes": [episode_to_json(e) for e in self.episodes]}
        return hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":")).encode()).hexdigest()[:16]

    def to_json(self) -> dict[str, Any]:
        return {
            "task": self.task, "version": self.version, "digest": self.digest, "params": dict(self.params),
            "episodes": [episode_to_json(e) for e in self.episodes],
        }

    @classmethod
    def from_json(cls, d: Mapping[str, Any], what: str = "episode set") -> "EpisodeSet":
        try:
            task = d["task"]
            out = cls(task, tuple(episode_from_json(task, e) for e in d["episodes"]), d.get("params", {}), d["version"])
        except (KeyError, TypeError) as exc:
            raise ValueRangeError(f"{what}: not an episode set ({exc})") from None
        if "digest" in d and d["digest"] != out.digest:
            raise ValueRangeError(f"{what}: digest {d['digest']} does not match its episodes ({out.digest}); the list was edited")
        return out

    def save(self, path: str | Path) -> Path:
        """Write as JSON (atomic)."""
        return save_json(path, self.to_json())

    @classmethod
    def load(cls, path: str | Path) -> "EpisodeSet":
        path = Path(path)
        try:
            d = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise InputFileError(path, f"cannot read an episode list ({exc})") from None
        try:
            return cls.from_json(d, what=str(path))
        except ValueRangeError as exc:
            raise InputFileError(path, str(exc).removeprefix(f"{path}: ")) from None


def save_benchmark(sets: Mapping[str, EpisodeSet], folder: str | Path) -> dict[str, Path]:
    """Write each set to ``folder/<task>.json``; returns the paths."""
    return {task: s.save(Path(folder) / f"{task}.json") for task, s in sets.items()}


def load_benchmark(folder: str | Path) -> dict[str, EpisodeSet]:
    """Read every ``<task>.json`` of :data:`TASKS` found in ``folder``."""
    folder = Path(folder)
    out = {t: EpisodeSet.load(folder / f"{t}.json") for t in TASKS if (folder / f"{t}.json").exists()}
    if not out:
        raise InputFileError(folder, f"no episode lists ({', '.join(t + '.json' for t in TASKS)}) in this folder")
    return out


# =========================================================================== generators
@dataclass(frozen=True)
class LocomotionConfig:
    """How locomotion pairs are drawn (defaults: DIMOS's rule plus the brief's distances).

    Attributes:
        pairs_per_room: episodes per room.
        agent_radius: clearance of start / goal from obstacles, metres: DIMOS's loose navmesh
            (0.2 m) plus 0.05 m, so that every start / goal is also walkable on the loose map
            built from the 4 cm SSO grid (:class:`ssomotion.synthesis.navigation.WalkableMap`).
        crop_margin: the chosen object's box is grown by this on each side (DIMOS: 1 m).
        min_dist, max_dist: start-goal distance range, metres.
        heading_noise: start heading = facing the goal + U(-noise, noise), radians.
        cell: raster cell of the connectivity check, metres.
        max_tries: draws per pair before giving up.
    """

    pairs_per_room: int = 10
    agent_radius: float = 0.25
    crop_margin: float = 1.0
    min_dist: float = 1.5
    max_dist: float = 4.0
    heading_noise: float = math.radians(30.0)
    cell: float = 0.05
    max_tries: int = 500


@dataclass(frozen=True)
class InteractionConfig:
    """How interaction start poses are drawn.

    Attributes:
        agent_radius: clearance of the start from obstacles, metres (as for locomotion).
        min_dist, max_dist: start distance from the target (xy), metres.
        heading_noise: start heading = facing the target + U(-noise, noise), radians.
        margin: free floor around the object in its own room, metres.
        cell: raster cell of the connectivity check, metres.
        max_tries: draws before giving up.
    """

    agent_radius: float = 0.25
    min_dist: float = 1.5
    max_dist: float = 2.5
    heading_noise: float = math.radians(30.0)
    margin: float = 3.0
    cell: float = 0.05
    max_tries: int = 500


DEFAULT_LOCOMOTION = LocomotionConfig()
DEFAULT_INTERACTION = InteractionConfig()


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


def _bbox_xy(anchor: Anchor) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    lo, hi = np.asarray(anchor.bbox, float)[:, :2]
    return lo, hi, (lo + hi) / 2


def sample_locomotion_pairs(scene_spec: SceneSpec, anchors: Sequence[Anchor], is_walkable: WalkableFn,
                            bounds_xy: np.ndarray, rng: np.random.Generator, n: int,
                            config: LocomotionConfig = DEFAULT_LOCOMOTION, prefix: str | None = None) -> list[LocomotionEpisode]:
    """``n`` locomotion episodes in one scene (the DIMOS rule; see the module docstring).

    Args:
        scene_spec: recorded in the episodes.
        anchors: objects to straddle; empty = start and goal anywhere on the walkable floor.
        is_walkable: ``(N, 2) -> (N,) bool`` at the start/goal clearance (or an object with
            ``is_walkable``, e.g. a navigation ``WalkableMap``).
        bounds_xy: ``(2, 2)`` [lo, hi] of the floor, metres.
        rng: the generator (the only source of randomness).
        n: episodes to draw.
        prefix: episode id prefix (default ``locomotion/<scene name>``).
    """
    is_walkable = as_walkable(is_walkable)
    raster = WalkableRaster.of(is_walkable, bounds_xy[0], bounds_xy[1], config.cell)
    prefix = prefix or f"locomotion/{scene_spec.name}"
    out: list[LocomotionEpisode] = []
    for _ in range(config.max_tries * n):
        if len(out) == n:
            break
        if anchors:
            a = anchors[int(rng.integers(len(anchors)))]
            lo, hi, c = _bbox_xy(a)
            lo, hi = lo - config.crop_margin, hi + config.crop_margin
            theta = rng.uniform(0.0, 2 * math.pi)
            u = np.array([math.cos(theta), math.sin(theta)])
            side = lambda s: (lambda p: (((p - c) @ u) * s > 0) & is_walkable(p))  # noqa: E731
            start, goal = _sample_where(rng, lo, hi, side(1.0)), _sample_where(rng, lo, hi, side(-1.0))
            around = a.instance
        else:
            start = _sample_where(rng, bounds_xy[0], bounds_xy[1], is_walkable)
            goal = _sample_where(rng, bounds_xy[0], bounds_xy[1], is_walkable)
            around = -1
        if start is None or goal is None:
            continue
        d = float(np.linalg.norm(goal - start))
        if not (config.min_dist <= d <= config.max_dist):
            continue
        r = raster.region_of(np.stack([start, goal]))
        if r[0] == 0 or r[0] != r[1]:
            continue
        heading = wrap_angle(heading_towards(start, goal) + rng.uniform(-config.heading_noise, config.heading_noise))
        out.append(LocomotionEpisode(f"{prefix}/{len(out):02d}", scene_spec, _xy(start), round(heading, 6), _xy(goal), int(around)))
    if len(out) < n:
        raise SSOMotionError(f"scene {scene_spec.name!r}: found only {len(out)} of {n} locomotion pairs; "
                             "the walkable floor may be too small for the distance range")
    return out


def sample_interaction_start(target: Sequence[float], is_walkable: WalkableFn, raster: WalkableRaster,
                             rng: np.random.Generator, config: InteractionConfig = DEFAULT_INTERACTION) -> tuple[tuple[float, float], float] | None:
    """A start ``((x, y), heading)`` at ``U(min_dist, max_dist)`` from the target's xy in a
    uniform direction, on walkable floor of the largest walkable region, facing the target
    plus noise; None when none is found in ``max_tries`` draws."""
    is_walkable = as_walkable(is_walkable)
    t = np.asarray(target, float)[:2]
    biggest = raster.largest_region()
    for _ in range(config.max_tries):
        r = math.sqrt(rng.uniform(config.min_dist**2, config.max_dist**2))  # uniform over the annulus
        a = rng.uniform(0.0, 2 * math.pi)
        p = t + r * np.array([math.cos(a), math.sin(a)])
        if is_walkable(p[None])[0] and raster.region_of(p[None])[0] == biggest:
            h = wrap_angle(heading_towards(p, t) + rng.uniform(-config.heading_noise, config.heading_noise))
            return _xy(p), round(h, 6)
    return None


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


def episode_surface(scene: Scene, episode: "InteractionEpisode") -> np.ndarray | None:
    """``(K, 2)`` polygon of the surface an interaction episode names (the object's seat /
    lying surface whose centre is its ``target``), or None when the scene has no annotated
    surfaces for it (SSO seats)."""
    if getattr(episode, "polygon", None) is not None:
        return np.asarray(episode.polygon, float)
    kind = surface_kind(episode.action)
    obj = next((o for o in scene.objects if o.instance == episode.instance), None)
    polys = [np.asarray(s["polygon"], float) for s in (obj.surfaces if obj is not None else ()) if s.get("kind") == kind]
    if not polys:
        return None
    t = np.asarray(episode.target, float)[:2]
    return min(polys, key=lambda p: float(np.linalg.norm(p.mean(0) - t)))


def _floor_bounds(scene: Scene) -> np.ndarray:
    """``(2, 2)`` [lo, hi] xy of the floor (procedural meta, else the scene's bounds)."""
    if "floor" in scene.meta:
        return np.asarray(scene.meta["floor"], float)
    return np.asarray(scene.bounds, float)[:, :2]


def locomotion_episodes(room_seeds: Sequence[int] = LOCOMOTION_ROOM_SEEDS, seed: int = 0,
                        config: LocomotionConfig = DEFAULT_LOCOMOTION) -> EpisodeSet:
    """The locomotion benchmark: ``config.pairs_per_room`` pairs in each cluttered room.

    Fully determined by ``room_seeds``, ``seed`` and ``config``; walkability is the rooms'
    exact geometry (:class:`FootprintWalkable` at ``config.agent_radius``).
    """
    episodes: list[LocomotionEpisode] = []
    for room_seed in room_seeds:
        spec = SceneSpec("cluttered_room", seed=int(room_seed))
        scene = spec.build()
        rng = np.random.default_rng([seed, int(room_seed)])
        walk = FootprintWalkable.of(scene, config.agent_radius)
        episodes += sample_locomotion_pairs(spec, object_anchors(scene), walk, _floor_bounds(scene), rng,
                                            config.pairs_per_room, config)
    params = {"generator": "locomotion_episodes", "room_seeds": [int(s) for s in room_seeds], "seed": seed, **asdict(config)}
    return EpisodeSet("locomotion", tuple(episodes), params)


def interaction_episodes(action: str, objects: Sequence[tuple[str, int]] | None = None, seed: int = 0,
                         config: InteractionConfig = DEFAULT_INTERACTION) -> EpisodeSet:
    """The sit or lie benchmark: one episode per object, each alone in a room of its own.

    Args:
        action: ``sit`` or ``lie``.
        objects: ``(category, build seed)`` pairs (default :data:`SIT_OBJECTS` /
            :data:`LIE_OBJECTS`).
        seed: seeds the object yaws and the start poses.
    """
    if action not in ("sit", "lie"):
        raise ValueRangeError(f"interaction action must be 'sit' or 'lie', got {action!r}")
    objects = tuple(objects if objects is not None else (SIT_OBJECTS if action == "sit" else LIE_OBJECTS))
    kind = surface_kind(action)
    episodes = []
    for k, (category, build_seed) in enumerate(objects):
        rng = np.random.default_rng([seed, k, int(build_seed), 1 if action == "sit" else 2])
        yaw = round(float(rng.uniform(-math.pi, math.pi)), 6)
        spec = SceneSpec("single_object", seed=int(build_seed), category=category, yaw=yaw, margin=config.margin)
        scene = spec.build()
        anchors = object_anchors(scene, kind)
        if not anchors:
            raise ValueRangeError(f"{category} has no {kind} surface; it cannot be a {action} object")
        a = anchors[0]
        walk = FootprintWalkable.of(scene, config.agent_radius)
        bounds = _floor_bounds(scene)
        raster = WalkableRaster.of(walk, bounds[0], bounds[1], config.cell)
        start = sample_interaction_start(a.target, walk, raster, rng, config)
        if start is None:
            raise SSOMotionError(f"{spec.name}: no walkable start {config.min_dist}-{config.max_dist} m from the {kind}")
        episodes.append(InteractionEpisode(f"{action}/{spec.name}", spec, action, a.instance, category, a.target, a.facing, *start))
    params = {"generator": "interaction_episodes", "action": action, "objects": [list(o) for o in objects], "seed": seed, **asdict(config)}
    return EpisodeSet(action, tuple(episodes), params)


def benchmark_episodes(seed: int = 0) -> dict[str, EpisodeSet]:
    """The procedural benchmark: ``{"locomotion": 5 rooms x 10, "sit": 10, "lie": 10}``."""
    return {"locomotion": locomotion_episodes(seed=seed), "sit": interaction_episodes("sit", seed=seed),
            "lie": interaction_episodes("lie", seed=seed)}


# --------------------------------------------------------------------------- prediction
def prediction_episodes(corpus_dir: str | Path, split: str = "test", history: int = 1, horizon: int = NUM_FRAMES,
                        limit: int | None = None) -> EpisodeSet:
    """One episode per window of ``MotionCorpus(corpus_dir, split=split)`` (the held-out,
    scene-paired windows), the first ``limit`` if given."""
    try:
        from ssomotion.data.dataset import MotionCorpus
    except ImportError as exc:  # the corpus module is written elsewhere
        raise SSOMotionError(f"prediction episodes need ssomotion.data.dataset.MotionCorpus ({exc})") from None
    corpus = MotionCorpus(corpus_dir, split=split)
    n = len(corpus) if limit is None else min(int(limit), len(corpus))
    return prediction_episodes_from_indices(corpus_dir, range(n), split, history, horizon)


def prediction_episodes_from_indices(corpus_dir: str | Path, indices: Iterable[int], split: str = "test", history: int = 1,
                                     horizon: int = NUM_FRAMES) -> EpisodeSet:
    """Prediction episodes for the given window indices of a corpus split (no corpus read)."""
    if history < 1 or horizon < 1:
        raise ValueRangeError(f"prediction episodes need history >= 1 and horizon >= 1, got {history}, {horizon}")
    d = str(corpus_dir)
    eps = tuple(PredictionEpisode(f"prediction/{split}/{int(i):06d}", d, split, int(i), history, horizon) for i in indices)
    params = {"generator": "prediction_episodes", "corpus_dir": d, "split": split, "history": history, "horizon": horizon}
    return EpisodeSet("prediction", eps, params)


# --------------------------------------------------------------------------- any scene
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
               seat_band: tuple[float, float] = (0.25, 0.80), tolerance: float = 0.045,
               min_share: float = 0.2) -> list[SeatCandidate]:
    """Seats and beds in a :class:`~ssomotion.occupancy.sso.SceneOccupancy`.

    Voxels of the ``labels`` classes are grouped into 26-connected clusters of one class
    (``min_voxels`` or more). Per cluster, the top of each (x, y) column is taken; the seat
    is the lowest plateau within ``seat_band`` above the floor: the lowest column-top height
    h such that at least ``min_share`` of the in-band columns lie within ``tolerance`` of it
    (arms, backs and pillows are higher, frames and rails narrower). The target is the
    centre of those columns at their mean top height.

    Args:
        occ: the scene occupancy.
        floor: floor height (default: the median top of ``floor`` voxels, else the grid bottom).
    """
    lab, _ = occ.dense()
    vs = occ.voxel_size
    z_top = occ.min_bound[2] + (np.arange(lab.shape[2]) + 1) * vs  # top of each voxel layer
    if floor is None:
        fl = np.argwhere(lab == GLOBAL.id_of("floor"))
        floor = float(np.median(z_top[fl[:, 2]])) if len(fl) else float(occ.min_bound[2])
    out = []
    for name in labels:
        if name not in GLOBAL.names:
            continue
        comp, n = ndimage.label(lab == GLOBAL.id_of(name), structure=np.ones((3, 3, 3), bool))
        for c in range(1, n + 1):
            ijk = np.argwhere(comp == c)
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
            xy = occ.min_bound[:2] + (ij[sel] + 0.5) * vs
            lo = occ.min_bound + ijk.min(0) * vs
            hi = occ.min_bound + (ijk.max(0) + 1) * vs
            c_xy = xy.mean(0)
            out.append(SeatCandidate(name, (round(float(c_xy[0]), 6), round(float(c_xy[1]), 6), round(h + floor, 6)),
                                     np.stack([lo, hi]), int(len(ijk))))
    return out


def scene_episodes(scene: Scene, spec: SceneSpec, is_walkable: WalkableFn, occupancy: Any = None, pairs: int = 10,
                   seed: int = 0, locomotion: LocomotionConfig = DEFAULT_LOCOMOTION,
                   interaction: InteractionConfig = DEFAULT_INTERACTION) -> dict[str, EpisodeSet]:
    """Episodes for any scene the user passes (PROX, Replica, a mesh, a procedural room).

    Args:
        scene: the scene (``spec`` must rebuild it).
        spec: its recipe, recorded in the episodes (``SceneSpec("file", path=...)``).
        is_walkable: its walkable map at the start clearance, ``(N, 2) -> (N,) bool`` (e.g.
            the navigation ``WalkableMap`` with the loose agent radius).
        occupancy: its SSO; seats are looked for there (:func:`find_seats`) when the scene
            has no annotated seat surfaces.
        pairs: locomotion episodes to draw.
        seed: seeds every draw.

    Returns ``{"locomotion": ..., "sit": ..., "lie": ...}`` (sit / lie only when seats are
    found). Locomotion pairs straddle the scene's objects, else its seats, else anywhere.
    """
    rng = np.random.default_rng([seed, 7])
    bounds = _floor_bounds(scene)
    seats = {"sit": object_anchors(scene, "seat"), "lie": object_anchors(scene, "lie")}
    if not seats["sit"] and not seats["lie"] and occupancy is not None:
        found = find_seats(occupancy)
        as_anchor = lambda s: Anchor(-1, s.label, s.bbox, s.target)  # noqa: E731
        seats = {"sit": [as_anchor(s) for s in found], "lie": [as_anchor(s) for s in found if s.label in LIE_LABELS]}
    anchors = object_anchors(scene) or seats["sit"]
    out = {"locomotion": EpisodeSet("locomotion", tuple(sample_locomotion_pairs(
        spec, anchors, is_walkable, bounds, rng, pairs, locomotion)), {"generator": "scene_episodes", "seed": seed, **asdict(locomotion)})}
    raster = WalkableRaster.of(is_walkable, bounds[0], bounds[1], interaction.cell)
    for action, found in seats.items():
        eps = []
        for k, a in enumerate(found):
            start = sample_interaction_start(a.target, is_walkable, raster, rng, interaction)
            if start is not None:
                eps.append(InteractionEpisode(f"{action}/{spec.name}/{k:02d}", spec, action, a.instance, a.category, a.target,
                                              a.facing, *start))
        if eps:
            out[action] = EpisodeSet(action, tuple(eps), {"generator": "scene_episodes", "seed": seed, **asdict(interaction)})
    return out
