"""Benchmark episodes: seeded, deterministic, versioned, saved as JSON; the episode types,
their lists (:class:`EpisodeSet`) and the samplers that draw them.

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

Scenes are referenced by a :class:`~ssomotion.evaluation.scenes.SceneSpec` (a recipe,
:mod:`ssomotion.evaluation.scenes`), never stored; the walkable floor the samplers draw on
comes from :mod:`ssomotion.evaluation.walkability`. An :class:`EpisodeSet` carries
:data:`BENCHMARK_VERSION` and a SHA-256 digest of its canonical JSON; loading checks it, so
an edited list is caught.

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

from ssomotion.body.heading import heading_towards, wrap_angle
from ssomotion.errors import InputFileError, SSOMotionError, ValueRangeError
from ssomotion.evaluation.metrics import as_walkable
from ssomotion.evaluation.scenes import Anchor, SceneSpec, _floor_bounds, find_seats, object_anchors
from ssomotion.evaluation.walkability import FootprintWalkable, WalkableFn, WalkableRaster
from ssomotion.io import save_json
from ssomotion.model.config import NUM_FRAMES
from ssomotion.scene.scene import Scene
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
            (lie); for a seat found in an SSO, as the planner judges it there; ``None`` when unknown.
        start: ``(x, y)`` start pelvis floor position, metres.
        heading: start heading, radians.
        polygon: ``((x, y), ...)`` the seat / lie surface's outline, metres, when the scene
            itself does not annotate it (a PROX file written from a procedural room, a seat found
            in an SSO), else None.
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


def locomotion_episodes(room_seeds: Sequence[int] = LOCOMOTION_ROOM_SEEDS, seed: int = 0,
                        config: LocomotionConfig = DEFAULT_LOCOMOTION) -> EpisodeSet:
    """The locomotion benchmark: ``config.pairs_per_room`` pairs in each cluttered room.

    Fully determined by ``room_seeds``, ``seed`` and ``config``; walkability is the rooms'
    exact geometry (:class:`~ssomotion.evaluation.walkability.FootprintWalkable` at ``config.agent_radius``).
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
def scene_episodes(scene: Scene, spec: SceneSpec, is_walkable: WalkableFn, occupancy: Any = None, pairs: int = 10,
                   seed: int = 0, locomotion: LocomotionConfig = DEFAULT_LOCOMOTION,
                   interaction: InteractionConfig = DEFAULT_INTERACTION) -> dict[str, EpisodeSet]:
    """Episodes for any scene the user passes (PROX, Replica, a mesh, a procedural room).

    Args:
        scene: the scene (``spec`` must rebuild it).
        spec: its recipe, recorded in the episodes (``SceneSpec("file", path=...)``).
        is_walkable: its walkable map at the start clearance, ``(N, 2) -> (N,) bool`` (e.g.
            the navigation ``WalkableMap`` with the loose agent radius).
        occupancy: its SSO; seats are looked for there (:func:`~ssomotion.evaluation.scenes.find_seats`: the planner's
            objects and surfaces, with their facing and outline) when the scene has no annotated seat surfaces.
        pairs: locomotion episodes to draw.
        seed: seeds every draw.

    Returns ``{"locomotion": ..., "sit": ..., "lie": ...}`` (sit / lie only when seats are
    found). Locomotion pairs straddle the scene's objects, else its seats, else anywhere.
    """
    rng = np.random.default_rng([seed, 7])
    bounds = _floor_bounds(scene)
    seats = {"sit": object_anchors(scene, "seat"), "lie": object_anchors(scene, "lie")}
    polygons: dict[str, list] = {"sit": [None] * len(seats["sit"]), "lie": [None] * len(seats["lie"])}
    if not seats["sit"] and not seats["lie"] and occupancy is not None:
        found = {action: find_seats(occupancy, action) for action in ("sit", "lie")}
        seats = {a: [Anchor(-1, s.label, s.bbox, s.target, s.facing) for s in f] for a, f in found.items()}
        polygons = {a: [s.polygon for s in f] for a, f in found.items()}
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
                                              a.facing, *start, polygon=polygons[action][k]))
        if eps:
            out[action] = EpisodeSet(action, tuple(eps), {"generator": "scene_episodes", "seed": seed, **asdict(interaction)})
    return out
