"""Scene-paired samples (HUMANISE-style, for the control branch): motions placed in
procedural cluttered rooms.

Rooms are :func:`ssomotion.scene.rooms.cluttered_room` (seed -> room, deterministic); their
SSO is cached once under the corpus (``rooms/room_<seed>.npz``) and tri-plane maps are
recomputed on load at each sample's anchor frame. Rooms with seeds below
:data:`TEST_SEED_START` are for training, the others held out for testing.

Episodes per room:

* walk: start and goal on opposite sides of a piece of furniture (as in DIMOS), joined by an
  A* path on the room's free floor (the SSO's obstacles seen from above, grown by the body's
  radius), shortened by line of sight; a synthetic walk is generated along it. Capture walk
  windows are also laid along such paths, their own direction of travel turned onto the
  path's.
* sit / stand up: on each seat surface, the pelvis target behind the seat's front edge
  (:func:`ssomotion.data.synthetic.seat_front_for`), facing the seat's front; a synthetic sit
  of that seat's height (or a stand-up) is moved there.
* lie / get up: on a bed or sofa lying surface, sitting on its long free side and lying with
  the head towards the surface's head end.

Every placed motion is checked against the room: its body vertices (a subset, every other
frame) must stay out of obstacle voxels (all occupied voxels except the floor; of the
supporting piece only what is higher than its support surface counts), allowing a small
fraction for contact (:data:`MAX_CONTACT_FRACTION`).
"""

from __future__ import annotations

import heapq
import logging
import math
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np
from scipy import ndimage

from ssomotion.body.heading import heading_of
from ssomotion.body.motion import Motion
from ssomotion.conventions import FPS
from ssomotion.data import synthetic as syn
from ssomotion.data.posing import BodyGeometry, forward_xy
from ssomotion.data.rotations import rot_z
from ssomotion.data.windows import PAIRED_STRIDE, WINDOW, Windows, cut_windows, direction_hint, to_canonical
from ssomotion.occupancy import SceneOccupancy, load_occupancy, voxelize
from ssomotion.scene.rooms import cluttered_room
from ssomotion.semantics.vocab import GLOBAL

log = logging.getLogger(__name__)

TEST_SEED_START = 10_000
#: Body radius for the free-floor map (m) and the obstacle height band seen from above.
BODY_RADIUS = 0.32
OBSTACLE_BAND = (0.05, 1.9)
#: Fraction of checked body vertices allowed inside obstacle voxels in any frame (contact).
MAX_CONTACT_FRACTION = 0.01
#: Support surfaces: obstacle voxels of the supporting piece start this high above it (m):
#: seat cushions; lying surfaces also carry pillows and bedding the head rests on.
SUPPORT_TOLERANCE = {"seat": 0.06, "lie": 0.16}
#: Vertices checked per frame (an even subset of the mesh).
CHECK_VERTICES = 700
FLOOR_ID = GLOBAL.index["floor"] if "floor" in GLOBAL.index else -1


# ============================================================================ rooms
@dataclass
class Room:
    """A procedural room and what pairing needs of it.

    Attributes:
        seed: the room seed (the scene reference stored with each sample).
        scene: the :class:`~ssomotion.scene.scene.Scene`.
        occ: its SSO.
        obstacles: ``(gx, gy, gz) bool`` occupied, non-floor voxels.
        free: ``(gx, gy) bool`` floor cells a body of :data:`BODY_RADIUS` can stand on.
    """

    seed: int
    scene: object
    occ: SceneOccupancy
    obstacles: np.ndarray
    free: np.ndarray

    @property
    def split(self) -> str:
        return "test" if self.seed >= TEST_SEED_START else "train"

    def cell_of(self, xy: np.ndarray) -> np.ndarray:
        return np.floor((np.asarray(xy) - self.occ.min_bound[:2]) / self.occ.voxel_size).astype(np.int64)

    def xy_of(self, cell: np.ndarray) -> np.ndarray:
        return self.occ.cell_xy(cell)


def room_path(rooms_dir: Path, seed: int) -> Path:
    return Path(rooms_dir) / f"room_{seed:05d}.npz"


def load_room(seed: int, rooms_dir: Path | None = None) -> Room:
    """Build (or read the cached SSO of) room ``seed``."""
    scene = cluttered_room(seed)
    path = room_path(rooms_dir, seed) if rooms_dir is not None else None
    if path is not None and path.is_file():
        occ = load_occupancy(path)
    else:
        occ = voxelize(scene)
        if path is not None:
            occ.save(path)
    lab, _ = occ.dense()
    obstacles = (lab > 0) & (lab != FLOOR_ID)
    return Room(seed, scene, occ, obstacles, _free_floor(occ, obstacles))


def _free_floor(occ: SceneOccupancy, obstacles: np.ndarray) -> np.ndarray:
    z = occ.layer_z(np.arange(obstacles.shape[2]))
    band = (z > OBSTACLE_BAND[0]) & (z < OBSTACLE_BAND[1])
    blocked = obstacles[:, :, band].any(axis=2)
    r = int(math.ceil(BODY_RADIUS / occ.voxel_size))
    yy, xx = np.mgrid[-r : r + 1, -r : r + 1]
    return ~ndimage.binary_dilation(blocked, structure=(xx**2 + yy**2) <= r * r)


@lru_cache(maxsize=8)
def cached_room_occupancy(path: str) -> SceneOccupancy:
    """The SSO at ``path``, kept in memory (a dataset reads the same rooms again and again)."""
    return load_occupancy(path)


# ============================================================================ paths
def astar(free: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> list[tuple[int, int]] | None:
    """Shortest 8-connected path of free cells from ``start`` to ``goal`` (inclusive), or None."""
    if not (free[start] and free[goal]):
        return None
    nx, ny = free.shape
    steps = [(dx, dy, math.hypot(dx, dy)) for dx in (-1, 0, 1) for dy in (-1, 0, 1) if dx or dy]
    g = {start: 0.0}
    came: dict = {}
    heap = [(math.dist(start, goal), start)]
    while heap:
        _, cur = heapq.heappop(heap)
        if cur == goal:
            path = [cur]
            while cur in came:
                cur = came[cur]
                path.append(cur)
            return path[::-1]
        for dx, dy, cost in steps:
            nxt = (cur[0] + dx, cur[1] + dy)
            if not (0 <= nxt[0] < nx and 0 <= nxt[1] < ny) or not free[nxt]:
                continue
            ng = g[cur] + cost
            if ng < g.get(nxt, np.inf):
                g[nxt], came[nxt] = ng, cur
                heapq.heappush(heap, (ng + math.dist(nxt, goal), nxt))
    return None


def _line_free(free: np.ndarray, a, b) -> bool:
    n = int(max(abs(b[0] - a[0]), abs(b[1] - a[1]))) + 1
    xs = np.round(np.linspace(a[0], b[0], n)).astype(int)
    ys = np.round(np.linspace(a[1], b[1], n)).astype(int)
    return bool(free[xs, ys].all())


def shorten(free: np.ndarray, cells: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """Drop path cells that a straight free line can skip (string pulling)."""
    out = [cells[0]]
    i = 0
    while i < len(cells) - 1:
        j = len(cells) - 1
        while j > i + 1 and not _line_free(free, cells[i], cells[j]):
            j -= 1
        out.append(cells[j])
        i = j
    return out


def smooth_polyline(points: np.ndarray, spacing: float = 0.05, corner: float = 0.35) -> np.ndarray:
    """``(N, 2)`` the polyline resampled every ``spacing`` m with its corners rounded over
    about ``corner`` m (a moving average of the resampled points, ends kept)."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(int(s[-1] / spacing), 2)
    u = np.linspace(0.0, s[-1], n)
    pts = np.stack([np.interp(u, s, points[:, 0]), np.interp(u, s, points[:, 1])], axis=1)
    k = max(1, int(round(corner / spacing)))
    padded = np.concatenate([np.repeat(pts[:1], k, 0), pts, np.repeat(pts[-1:], k, 0)])
    kernel = np.ones(2 * k + 1) / (2 * k + 1)
    sm = np.stack([np.convolve(padded[:, i], kernel, mode="valid") for i in range(2)], axis=1)
    sm[0], sm[-1] = pts[0], pts[-1]
    return sm


def walk_route(room: Room, rng: np.random.Generator, tries: int = 20) -> np.ndarray | None:
    """``(N, 2)`` a smoothed free route between two points on opposite sides of a random
    piece of furniture, at least 2 m long, or None."""
    objects = list(room.scene.objects)
    if not objects:
        return None
    for _ in range(tries):
        obj = objects[int(rng.integers(len(objects)))]
        centre = obj.bbox.mean(axis=0)[:2]
        radius = 0.5 * np.linalg.norm(obj.bbox[1, :2] - obj.bbox[0, :2])
        u = forward_xy(rng.uniform(-np.pi, np.pi))
        d = radius + rng.uniform(0.5, 1.2)
        a, b = room.cell_of(centre - d * u), room.cell_of(centre + d * u)
        if not all(0 <= c[i] < room.free.shape[i] for c in (a, b) for i in (0, 1)):
            continue
        a, b = _nearest_free(room.free, a), _nearest_free(room.free, b)
        if a is None or b is None:
            continue
        cells = astar(room.free, a, b)
        if cells is None:
            continue
        pts = room.xy_of(np.array(shorten(room.free, cells)))
        if np.linalg.norm(np.diff(pts, axis=0), axis=1).sum() < 2.0:
            continue
        for corner in (0.35, 0.2, 0.1, 0.0):  # round the corners as much as the free floor allows
            route = smooth_polyline(pts, corner=corner) if corner else smooth_polyline(pts, corner=0.05)
            if room.free[tuple(room.cell_of(route).T)].all():
                return route
    return None


def _nearest_free(free: np.ndarray, cell: np.ndarray, radius: int = 6) -> tuple[int, int] | None:
    x0, y0 = int(cell[0]), int(cell[1])
    best = None
    for dx in range(-radius, radius + 1):
        for dy in range(-radius, radius + 1):
            x, y = x0 + dx, y0 + dy
            if 0 <= x < free.shape[0] and 0 <= y < free.shape[1] and free[x, y]:
                d = dx * dx + dy * dy
                if best is None or d < best[0]:
                    best = (d, (x, y))
    return None if best is None else best[1]


# ============================================================================ checks
def check_vertices(body_model) -> np.ndarray:
    """Indices of the :data:`CHECK_VERTICES` mesh vertices used for collision checks."""
    n = body_model.num_vertices
    return np.linspace(0, n - 1, min(CHECK_VERTICES, n)).astype(np.int64)


def obstacles_for(room: Room, support=None, support_height: float | None = None, kind: str = "seat") -> np.ndarray:
    """The room's obstacle grid, without the voxels of ``support`` (a SceneObject) at or
    below ``support_height + SUPPORT_TOLERANCE[kind]``."""
    if support is None:
        return room.obstacles
    obst = room.obstacles.copy()
    occ = room.occ
    lo = np.maximum(np.floor((support.bbox[0] - 0.03 - occ.min_bound) / occ.voxel_size).astype(int), 0)
    hi = np.minimum(np.ceil((support.bbox[1] + 0.03 - occ.min_bound) / occ.voxel_size).astype(int), occ.grid_size)
    ztop = int(np.floor((support_height + SUPPORT_TOLERANCE[kind] - occ.min_bound[2]) / occ.voxel_size))
    obst[lo[0] : hi[0], lo[1] : hi[1], lo[2] : min(max(ztop, lo[2]), hi[2])] = False
    return obst


def contact_fraction(room: Room, obstacles: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """``(T,)`` fraction of the given body vertices ``(T, V, 3)`` inside obstacle voxels, per
    frame (outside the room's grid counts as free)."""
    ijk = room.occ.voxel_of(vertices)
    inside = ((ijk >= 0) & (ijk < room.occ.grid_size)).all(-1)
    ijk = np.where(inside[..., None], ijk, 0)
    hit = obstacles[ijk[..., 0], ijk[..., 1], ijk[..., 2]] & inside
    return hit.mean(axis=-1)


def collision_free(room: Room, motion: Motion, body_model, obstacles: np.ndarray | None = None, every: int = 2) -> bool:
    """Whether the motion stays out of the room's obstacles (see the module docstring)."""
    obstacles = room.obstacles if obstacles is None else obstacles
    frames = motion.replace(params=motion.params[::every], actions=())
    verts = frames.vertices(body_model)[:, check_vertices(body_model)]
    return bool(contact_fraction(room, obstacles, verts).max() <= MAX_CONTACT_FRACTION)


# ============================================================================ samples
@dataclass
class PairedWindows:
    """Scene-paired windows (N): canonical motion/joints, world anchors, goals and hints.

    ``goal (N, 3)`` / ``goal_joints (N, 22, 3)`` and ``dir_hint (N, 66)`` are in each
    window's canonical frame; ``target (N,)`` the supporting object's instance (-1: none).
    """

    windows: Windows
    room_seed: int
    source: str
    clip_id: str
    goal: np.ndarray
    goal_joints: np.ndarray
    dir_hint: np.ndarray
    target: int = -1
    meta: dict = field(default_factory=dict)


def _paired(motion: Motion, body_model, room: Room, source: str, clip_id: str, goal_frame: int | None, target: int = -1,
            joints: np.ndarray | None = None, stride: int = PAIRED_STRIDE, starts: np.ndarray | None = None) -> PairedWindows | None:  # fmt: skip
    """Windows of a placed motion with goals: ``goal_frame`` (the contact / final pose) for
    sit, stand-up and lie; None for walking (each window's goal is its own last-frame pelvis,
    the waypoint reached at the end of the round)."""
    joints = motion.joints(body_model).astype(np.float64) if joints is None else joints
    w = cut_windows(motion, body_model, stride=stride, joints=joints)
    if starts is not None:
        keep = np.isin(w.start, starts)
        w = Windows(*(a[keep] for a in (w.motion, w.joints, w.action, w.start, w.anchor_pelvis, w.anchor_heading)))
    if len(w) == 0:
        return None
    r, t = to_canonical(w.anchor_heading, w.anchor_pelvis)
    first = w.joints[:, 0].astype(np.float64)
    if goal_frame is None:
        goal_j = w.joints[:, -1].astype(np.float64)
        hint = direction_hint(goal_j, first, pelvis_only=True)
    else:
        goal_j = np.einsum("nij,kj->nki", r, joints[goal_frame]) + t[:, None, :]
        hint = direction_hint(goal_j, first, pelvis_only=False)
    return PairedWindows(w, room.seed, source, clip_id, goal_j[:, 0].astype(np.float32), goal_j.astype(np.float32), hint, target)


def place(motion: Motion, xy: np.ndarray, yaw: float, body_model) -> Motion:
    """A canonical clip (origin, facing +y) moved to world ``xy``, turned by ``yaw``."""
    return motion.transformed(rot_z(yaw), np.array([xy[0], xy[1], 0.0]), body_model)


def synthetic_walk_episode(room: Room, rng, geom: BodyGeometry, body_model) -> PairedWindows | None:
    route = walk_route(room, rng)
    if route is None:
        return None
    motion = syn.walk(rng, geom, path=route)
    if not collision_free(room, motion, body_model):
        return None
    return _paired(motion, body_model, room, "synthetic", f"synthetic/walk_room{room.seed}", None)


def capture_walk_windows(room: Room, rng, windows: Windows, source: str, clip_id: str, body_model, count: int) -> list[PairedWindows]:
    """Up to ``count`` capture walk windows laid along free routes of the room."""
    out = []
    route = walk_route(room, rng)
    if route is None or len(windows) == 0:
        return out
    seg = np.linalg.norm(np.diff(route, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    for i in rng.permutation(len(windows))[: 3 * count]:
        travel = windows.joints[i, -1, 0, :2] - windows.joints[i, 0, 0, :2]
        dist = float(np.linalg.norm(travel))
        if dist < 0.2 or s[-1] < dist + 0.2:
            continue
        a = rng.uniform(0.0, s[-1] - dist)
        p = np.array([np.interp(a, s, route[:, 0]), np.interp(a, s, route[:, 1])])
        q = np.array([np.interp(a + dist, s, route[:, 0]), np.interp(a + dist, s, route[:, 1])])
        # turn the window so its own travel direction lies along p -> q
        yaw = math.atan2(q[1] - p[1], q[0] - p[0]) - math.atan2(travel[1], travel[0])
        m = Motion(windows.motion[i], fps=FPS, actions=("walk",) * WINDOW)
        placed = place(m, p, yaw, body_model)
        if not collision_free(room, placed, body_model):
            continue
        pw = _paired(placed, body_model, room, source, clip_id, None)
        if pw is not None:
            out.append(pw)
        if len(out) >= count:
            break
    return out


def _seat_target(surface: dict, seat_height: float) -> tuple[np.ndarray, float] | None:
    """Pelvis target xy behind the seat's front edge and the seated heading."""
    poly = np.asarray(surface["polygon"], dtype=np.float64)
    front = np.asarray(surface.get("front", (0.0, 1.0)), dtype=np.float64)
    front /= np.linalg.norm(front)
    centre = poly.mean(axis=0)
    edge = float(((poly - centre) @ front).max())
    target = centre + (edge - syn.seat_front_for(seat_height)) * front
    return target, heading_of(front)


def sit_episodes(room: Room, rng, geom: BodyGeometry, body_model, stand_up: bool = False) -> list[PairedWindows]:
    """A sit (or stand-up) on every seat surface of the room that has room for it. A share
    (:data:`~ssomotion.data.synthetic.APPROACH_SHARE`) first steps to the seat from a random
    approach; where that approach collides, the sit starts from the approach pose behind
    the seat's front instead (back to the seat, no turn), then on its seated feet. Every
    clip passes the whole-motion clip checks first."""
    out = []
    for obj in room.scene.objects:
        for k, surf in enumerate(s for s in obj.surfaces if s["kind"] == "seat"):
            h = float(surf["height"])
            if not 0.3 <= h <= 0.7:
                continue
            target_xy, yaw = _seat_target(surf, h)
            gen = syn.stand_up if stand_up else syn.sit_down
            drawn = syn.SitApproach.sample(rng) if rng.random() < syn.APPROACH_SHARE else None
            starts = [drawn] + ([syn.SitApproach(drawn.distance, 0.0, 0.0), None] if drawn is not None else [])
            placed = info = None
            obstacles = obstacles_for(room, obj, h)
            for approach in dict.fromkeys(starts):
                motion, info, _ = syn.checked(lambda: gen(rng, geom, h, approach=approach), body_model, tries=2)
                if motion is None:
                    continue
                placed = place(motion, target_xy, yaw, body_model)
                if collision_free(room, placed, body_model, obstacles):
                    break
                placed = None
            if placed is None:
                continue
            action = "stand_up" if stand_up else "sit"
            pw = _paired(placed, body_model, room, "synthetic", f"synthetic/{action}_room{room.seed}_{obj.instance}_{k}",
                         info.contact if not stand_up else len(placed) - 1, target=obj.instance)  # fmt: skip
            if pw is not None:
                out.append(pw)
    return out


def lie_episodes(room: Room, rng, geom: BodyGeometry, body_model, get_up: bool = False) -> list[PairedWindows]:
    """A lie (or get-up) on every lying surface long enough for the body."""
    out = []
    for obj in room.scene.objects:
        for surf in (s for s in obj.surfaces if s["kind"] == "lie"):
            placed_info = _lie_placement(surf, rng)
            if placed_info is None:
                continue
            origin, yaw, head, depth = placed_info
            h = float(surf["height"])
            gen = syn.get_up if get_up else syn.lie_down
            motion, info = gen(rng, geom, h, head=head, depth=depth)
            placed = place(motion, origin, yaw, body_model)
            if not collision_free(room, placed, body_model, obstacles_for(room, obj, h, "lie")):
                continue
            action = "stand_up" if get_up else "lie"
            pw = _paired(placed, body_model, room, "synthetic", f"synthetic/{action}_room{room.seed}_{obj.instance}",
                         info.contact if not get_up else len(placed) - 1, target=obj.instance)  # fmt: skip
            if pw is not None:
                out.append(pw)
    return out


def _lie_placement(surf: dict, rng) -> tuple[np.ndarray, float, float, float] | None:
    """Canonical-origin xy, yaw, head sign and depth for lying on ``surf`` from one of its
    long sides (canonical: edge along x at y = 0, surface at y < 0)."""
    poly = np.asarray(surf["polygon"], dtype=np.float64)
    head_dir = np.asarray(surf.get("head", (1.0, 0.0)), dtype=np.float64)
    head_dir /= np.linalg.norm(head_dir)
    side = np.array([-head_dir[1], head_dir[0]])
    centre = poly.mean(axis=0)
    along = (poly - centre) @ head_dir
    across = (poly - centre) @ side
    length, width = along.max() - along.min(), across.max() - across.min()
    if length < 1.75 or width < 0.5:
        return None
    sgn = 1.0 if rng.random() < 0.5 else -1.0  # which long side to sit on
    n_out = sgn * side
    edge_point_offset = float(((poly - centre) @ n_out).max())
    yaw = heading_of(n_out)
    x_axis = np.array([math.cos(yaw), math.sin(yaw)])  # canonical +x in the world
    head = 1.0 if x_axis @ head_dir > 0 else -1.0
    # pelvis about 0.95 m from the head end (head top ~0.85 m above the pelvis)
    head_end = float(along.max())
    pelvis_along = head_end - rng.uniform(0.9, 1.0)
    if pelvis_along - along.min() < 0.8:  # the legs would hang over the foot end
        pelvis_along = 0.5 * (along.max() + along.min()) + (head_end - along.max())
    origin = centre + edge_point_offset * n_out + pelvis_along * head_dir
    depth = float(min(rng.uniform(0.3, 0.5), 0.5 * width))
    return origin, yaw, head, depth


# ============================================================================ build
def room_seeds(split: str):
    """Room seeds of a split, in order: 0, 1, 2, ... (train); 10000, 10001, ... (test)."""
    k = TEST_SEED_START if split == "test" else 0
    while True:
        yield k
        k += 1


def room_episodes(room: Room, rng: np.random.Generator, geom: BodyGeometry, body_model, walk_windows: list) -> list[PairedWindows]:
    """Every episode of one room: two synthetic walks, capture walk windows along a route,
    a sit or a stand-up on each seat, a lie or a get-up on each long lying surface."""
    out = [pw for pw in (synthetic_walk_episode(room, rng, geom, body_model) for _ in range(2)) if pw is not None]
    if walk_windows:
        source, clip_id, windows = walk_windows[int(rng.integers(len(walk_windows)))]
        out += capture_walk_windows(room, rng, windows, source, clip_id, body_model, count=6)
    out += sit_episodes(room, rng, geom, body_model, stand_up=bool(rng.random() < 0.5))
    out += lie_episodes(room, rng, geom, body_model, get_up=bool(rng.random() < 0.5))
    return out


def build_paired(folder: Path, body_model, cfg, walk_windows: list, issues) -> dict:
    """Scene-paired shards into ``folder`` (``cfg.paired`` windows in all, about
    ``cfg.test_fraction`` of them from held-out rooms); returns the manifest part."""
    from ssomotion.body.motion import ACTIONS
    from ssomotion.data.clips import SOURCES
    from ssomotion.data.shards import ShardWriter, progress_bar
    from ssomotion.io import file_sha256

    folder = Path(folder)
    rooms_dir = folder / "rooms"
    geom = BodyGeometry.of(body_model)
    n_test = max(1, int(round(cfg.paired * cfg.test_fraction))) if cfg.paired > 1 else 0
    targets = {"train": cfg.paired - n_test, "test": n_test}
    counts = {s: {a: 0 for a in ACTIONS} for s in targets}
    rooms: dict[str, list[int]] = {s: [] for s in targets}
    shards, hashes, clips = {}, {}, []
    for split, target in targets.items():
        writer = ShardWriter(folder, split, cfg.shard_size)
        seeds = room_seeds(split)
        bar = progress_bar(None, cfg.progress, total=target, desc=f"paired {split}", unit="win")
        failures = 0
        while writer.count < target and failures < 20:
            seed = next(seeds)
            try:
                room = load_room(seed, rooms_dir)
            except Exception as e:  # a room that cannot be built is skipped, not fatal
                issues.add(f"room {seed}: could not be built ({type(e).__name__}: {e})")
                failures += 1
                continue
            rng = np.random.default_rng([cfg.seed, seed])
            episodes = room_episodes(room, rng, geom, body_model, walk_windows)
            failures = failures + 1 if not episodes else 0
            rooms[split].append(seed)
            name = room_path(rooms_dir, seed).name
            hashes[f"paired/rooms/{name}"] = file_sha256(room_path(rooms_dir, seed))
            for pw in episodes:
                w = pw.windows
                n = min(len(w), target - writer.count)
                if n <= 0:
                    break
                sl = slice(0, n)
                writer.add(
                    motion=w.motion[sl], joints=w.joints[sl], action=w.action[sl].astype(np.int8),
                    source=np.full(n, SOURCES.index(pw.source), np.int8), clip=np.full(n, len(clips), np.int32),
                    start=w.start[sl].astype(np.int32), room_seed=np.full(n, pw.room_seed, np.int32),
                    anchor_pelvis=w.anchor_pelvis[sl].astype(np.float32), anchor_heading=w.anchor_heading[sl].astype(np.float32),
                    goal=pw.goal[sl], goal_joints=pw.goal_joints[sl], dir_hint=pw.dir_hint[sl], target=np.full(n, pw.target, np.int16),
                )  # fmt: skip
                for a in w.action[sl]:
                    counts[split][ACTIONS[a]] += 1
                clips.append({"id": pw.clip_id, "source": pw.source, "split": split, "room": pw.room_seed,
                              "target": pw.target, "windows": n})  # fmt: skip
                bar.update(n)
        bar.close()
        if writer.count < target:
            issues.add(f"paired {split}: only {writer.count} of {target} windows could be placed")
        writer.close()
        shards[split] = writer.files
        hashes.update({f"paired/{k}": v for k, v in writer.hashes.items()})
    return {"counts": counts, "shards": shards, "hashes": hashes, "clips": clips,
            "rooms": {**rooms, "test_seed_start": TEST_SEED_START, "generator": "cluttered_room", "dir": "paired/rooms"}}  # fmt: skip
