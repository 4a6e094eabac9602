"""Walkable floor maps from the SSO, shortest paths on them and timed waypoints.

The official code plans on DIMOS navmeshes of agent radius 0.2 (loose), 0.12 (middle) and
0.06 m (tight). Here the same is done on the SSO's own grid:

* **floor height**: the most common top layer of floor-labelled voxels, or, without a
  floor label, the most common lowest occupied layer of the columns;
* **free cells**: columns (``(gx, gy)`` cells of the voxel size) with occupancy at floor
  height and none in the obstacle band (0.1-1.8 m above the floor); small floor holes are
  closed first;
* **walkable cells**: free cells whose clearance (Euclidean distance transform, to the
  nearest non-free cell's edge) is at least the agent radius;
* **paths**: A* over the 8-connected walkable grid (no corner cutting, octile heuristic),
  each step costing more near obstacles (clearance below ``config.comfort``), then
  string-pulled (a waypoint is dropped whenever the segment that skips it stays on
  walkable cells no closer to obstacles than the A* path there) and timed by a speed.

Coordinates: world x, y in metres; cell ``(i, j)`` has its centre at
``min_bound[:2] + (i + 0.5, j + 0.5) * voxel_size`` (the SSO's voxel columns).
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from scipy import ndimage

from ssomotion.body.heading import heading_of
from ssomotion.errors import SSOMotionError
from ssomotion.occupancy import analysis
from ssomotion.occupancy.sso import SceneOccupancy
from ssomotion.synthesis.config import DEFAULT_NAVIGATION, DEFAULT_TIMING, NavigationConfig

_SQRT2 = math.sqrt(2.0)
_NEIGHBOURS = ((1, 0, 1.0), (-1, 0, 1.0), (0, 1, 1.0), (0, -1, 1.0), (1, 1, _SQRT2), (1, -1, _SQRT2), (-1, 1, _SQRT2), (-1, -1, _SQRT2))


def floor_height(occ: SceneOccupancy, config: NavigationConfig = DEFAULT_NAVIGATION) -> float:
    """World z of the floor, metres (:func:`ssomotion.occupancy.analysis.floor_height` of
    ``config.floor_labels``)."""
    return analysis.floor_height(occ, config.floor_labels)


@dataclass(frozen=True, eq=False)
class Path:
    """A timed polyline on the floor.

    Attributes:
        waypoints: ``(K, 2) float64`` world x, y, metres (K >= 1); the first is the start,
            the last the goal actually reached (snapped onto the map when needed).
        speed: m/s it is walked at.
        radius: name of the walkable map it was planned on (``loose`` / ``middle`` / ...).
        goal_requested: ``(2,)`` the goal asked for (before snapping).
    """

    waypoints: np.ndarray
    speed: float
    radius: str = ""
    goal_requested: np.ndarray | None = None

    @property
    def lengths(self) -> np.ndarray:
        """``(K - 1,)`` segment lengths, metres."""
        return np.linalg.norm(np.diff(self.waypoints, axis=0), axis=1)

    @property
    def cumulative(self) -> np.ndarray:
        """``(K,)`` distance along the path at each waypoint, metres."""
        return np.concatenate([[0.0], np.cumsum(self.lengths)])

    @property
    def length(self) -> float:
        return float(self.lengths.sum())

    @property
    def times(self) -> np.ndarray:
        """``(K,)`` seconds at which each waypoint is reached."""
        return self.cumulative / self.speed

    @property
    def duration(self) -> float:
        return self.length / self.speed

    @property
    def goal(self) -> np.ndarray:
        return self.waypoints[-1]

    @property
    def goal_snap(self) -> float:
        """How far the reached goal lies from the requested one, metres."""
        return 0.0 if self.goal_requested is None else float(np.linalg.norm(self.goal - self.goal_requested))

    @property
    def final_heading_deg(self) -> float | None:
        """Heading of the last segment (0 = +y, counter-clockwise), or None for a point."""
        d = np.diff(self.waypoints, axis=0)
        d = d[np.linalg.norm(d, axis=1) > 1e-9]
        return None if len(d) == 0 else math.degrees(heading_of(d[-1]))

    def position_at(self, t: np.ndarray | float) -> np.ndarray:
        """``(..., 2)`` position at times ``t`` seconds (clamped to the path)."""
        s = np.clip(np.asarray(t, float) * self.speed, 0.0, self.length)
        cum = self.cumulative
        return np.stack([np.interp(s, cum, self.waypoints[:, 0]), np.interp(s, cum, self.waypoints[:, 1])], -1)

    def sample(self, fps: float = DEFAULT_TIMING.fps) -> np.ndarray:
        """``(T, 2)`` positions at every frame from the start to the goal (both included)."""
        n = max(1, int(math.ceil(self.duration * fps - 1e-9)))
        return self.position_at(np.arange(n + 1) / fps)


@dataclass(eq=False)
class WalkableMap:
    """Walkable floor cells of a scene for one agent radius.

    Attributes:
        walkable: ``(gx, gy) bool`` cells the agent's centre may occupy.
        free: ``(gx, gy) bool`` floor cells with nothing in the obstacle band.
        support: ``(gx, gy) bool`` cells with floor under them.
        clearance: ``(gx, gy) float32`` distance from a free cell centre to the nearest
            non-free cell's edge, metres (0 off the free area).
        origin: ``(2,)`` world x, y of the corner of cell (0, 0), metres.
        cell: cell edge, metres (the SSO voxel size).
        floor_z: floor height, metres.
        radius: agent radius, metres; ``radius_name`` its name.
    """

    walkable: np.ndarray
    free: np.ndarray
    support: np.ndarray
    clearance: np.ndarray
    origin: np.ndarray
    cell: float
    floor_z: float
    radius: float
    radius_name: str
    config: NavigationConfig = field(default=DEFAULT_NAVIGATION, repr=False)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_occupancy(cls, occ: SceneOccupancy, radius: str | float = "loose",
                       config: NavigationConfig = DEFAULT_NAVIGATION, floor_z: float | None = None) -> "WalkableMap":
        """The walkable map of ``occ`` for an agent radius (a name of ``config.radii`` or metres)."""
        name, r = config.radius(radius)
        fz = floor_height(occ, config) if floor_z is None else float(floor_z)
        vs = occ.voxel_size
        gx, gy = int(occ.grid_size[0]), int(occ.grid_size[1])
        z = occ.layer_z(occ.index[:, 2]) - fz
        ij = occ.index[:, :2].astype(np.int64)
        support = np.zeros((gx, gy), bool)
        near_floor = np.abs(z) <= config.support_band
        support[ij[near_floor, 0], ij[near_floor, 1]] = True
        holes = int(round(config.fill_holes / vs))
        if holes > 0:
            support = ndimage.binary_closing(np.pad(support, holes), iterations=holes)[holes:-holes, holes:-holes]
        lo, hi = config.obstacle_band
        blocked = (z > lo) & (z < hi)
        obstacle = np.zeros((gx, gy), bool)
        obstacle[ij[blocked, 0], ij[blocked, 1]] = True
        free = support & ~obstacle
        clearance = _clearance(free, vs)
        walkable = free & (clearance >= r - 1e-9)
        return cls(walkable, free, support, clearance, np.asarray(occ.min_bound[:2], float), vs, fz, r, name, config)

    # ------------------------------------------------------------------ cells
    @property
    def shape(self) -> tuple[int, int]:
        return tuple(self.walkable.shape)  # type: ignore[return-value]

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """``(xmin, xmax, ymin, ymax)`` metres, for ``matplotlib.imshow(extent=...)``."""
        gx, gy = self.shape
        return (self.origin[0], self.origin[0] + gx * self.cell, self.origin[1], self.origin[1] + gy * self.cell)

    def cell_of(self, xy: np.ndarray) -> np.ndarray:
        """``(..., 2) int64`` cell indices of world points ``(..., 2)`` (may lie off the grid)."""
        return np.floor((np.asarray(xy, float)[..., :2] - self.origin) / self.cell).astype(np.int64)

    def center_of(self, ij: np.ndarray) -> np.ndarray:
        """``(..., 2)`` world centres of cells ``(..., 2)``."""
        return self.origin + (np.asarray(ij, float) + 0.5) * self.cell

    def _inside(self, ij: np.ndarray) -> np.ndarray:
        return ((ij >= 0) & (ij < np.asarray(self.shape))).all(-1)

    def is_walkable(self, xy: np.ndarray) -> np.ndarray:
        """``(...) bool`` whether world points ``(..., 2)`` lie on walkable cells."""
        ij = self.cell_of(xy)
        inside = self._inside(ij)
        ij = np.where(inside[..., None], ij, 0)
        return inside & self.walkable[ij[..., 0], ij[..., 1]]

    def segment_points(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """``(n, 2)`` points along the segment ``a -> b``, a quarter cell apart (ends included)."""
        n = max(2, int(math.ceil(np.linalg.norm(np.asarray(b) - np.asarray(a)) / (0.25 * self.cell))) + 1)
        return np.linspace(a, b, n)

    def segment_walkable(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Whether the straight segment ``a -> b`` (world ``(2,)``) stays on walkable cells."""
        return bool(self.is_walkable(self.segment_points(a, b)).all())

    def components(self) -> np.ndarray:
        """``(gx, gy) int32`` 8-connected component id of each walkable cell (0 = none)."""
        return ndimage.label(self.walkable, structure=np.ones((3, 3), bool))[0]

    def region(self, xy: Sequence[float]) -> np.ndarray:
        """``(gx, gy) bool`` the walkable cells reachable from the walkable point ``xy``
        (world ``(2,)``, e.g. from :meth:`nearest`): its 8-connected component."""
        comp = self.components()
        ij = self.cell_of(xy)
        return comp == comp[ij[0], ij[1]]

    def nearest(self, xy: Sequence[float], mask: np.ndarray | None = None) -> tuple[np.ndarray, float]:
        """The cell of ``mask`` (default: walkable) nearest to ``xy`` and its distance, metres.

        The returned point is ``xy`` itself when it lies on a ``mask`` cell, else that cell's
        centre. Raises :class:`SSOMotionError` when ``mask`` is empty.
        """
        mask = self.walkable if mask is None else mask
        if not mask.any():
            raise SSOMotionError(f"the {self.radius_name} walkable map has no walkable cells")
        p = np.asarray(xy, float)[:2]
        ij = self.cell_of(p)
        if self._inside(ij) and mask[ij[0], ij[1]]:
            return p, 0.0
        cells = np.argwhere(mask)
        centres = self.center_of(cells)
        d = np.linalg.norm(centres - p, axis=1)
        k = int(d.argmin())
        return centres[k], float(d[k])

    # ------------------------------------------------------------------ planning
    def plan(self, start_xy: Sequence[float], goal_xy: Sequence[float], speed: float | None = None) -> Path:
        """Shortest collision-free path from ``start_xy`` to ``goal_xy`` (world ``(2,)``, metres).

        A start off the map (within ``config.start_snap``) starts from the nearest walkable
        cell; a goal inside furniture or otherwise off the start's walkable region moves to
        its nearest reachable cell when that is within ``config.goal_snap``. The path
        starts at ``start_xy`` itself.

        Raises:
            SSOMotionError: the start is far from any walkable cell, or the goal is
            unreachable (its nearest reachable cell is farther than ``config.goal_snap``).
        """
        speed = DEFAULT_TIMING.speed("walk") if speed is None else float(speed)
        start = np.asarray(start_xy, float)[:2]
        goal = np.asarray(goal_xy, float)[:2]
        s_xy, s_d = self.nearest(start)
        if s_d > self.config.start_snap:
            raise SSOMotionError(f"start ({start[0]:.2f}, {start[1]:.2f}) is {s_d:.2f} m from the nearest walkable floor "
                                 f"({self.radius_name} map, agent radius {self.radius:.2f} m)")
        s_ij = self.cell_of(s_xy)
        g_xy, g_d = self.nearest(goal, self.region(s_xy))
        if g_d > self.config.goal_snap:
            raise SSOMotionError(f"goal ({goal[0]:.2f}, {goal[1]:.2f}) is unreachable from ({start[0]:.2f}, {start[1]:.2f}) on the "
                                 f"{self.radius_name} map (agent radius {self.radius:.2f} m): the nearest reachable floor is {g_d:.2f} m away")
        cells = astar(self.walkable, tuple(s_ij), tuple(self.cell_of(g_xy)), self.comfort_penalty())
        if cells is None:  # cannot happen: same component
            raise SSOMotionError(f"goal ({goal[0]:.2f}, {goal[1]:.2f}) is unreachable from ({start[0]:.2f}, {start[1]:.2f})")
        pts = [s_xy] + [self.center_of(c) for c in cells[1:-1]] + [g_xy]
        pts = self.shortcut(np.asarray(pts), self.comfort_floor(np.asarray(cells)))
        if s_d > 0:
            pts = np.concatenate([start[None], pts])
        return Path(_dedupe(pts), speed, self.radius_name, goal)

    def comfort_penalty(self) -> np.ndarray:
        """``(gx, gy) float`` extra cost factor of stepping onto each cell:
        ``comfort_weight * max(0, comfort - clearance) / comfort``."""
        c = max(self.config.comfort, 1e-9)
        return self.config.comfort_weight * np.clip(c - self.clearance, 0.0, None) / c

    def comfort_floor(self, cells: np.ndarray) -> np.ndarray:
        """``(K,)`` clearance a shortcut past A* path cells ``(K, 2)`` must keep: the path's
        own clearance there, capped at ``config.comfort``, less half a cell."""
        return np.minimum(self.clearance[cells[:, 0], cells[:, 1]], self.config.comfort) - 0.5 * self.cell

    def segment_clearance(self, a: np.ndarray, b: np.ndarray) -> float:
        """Least clearance (metres) of the cells under the segment ``a -> b`` (0 off the free area)."""
        ij = self.cell_of(self.segment_points(a, b))
        if not self._inside(ij).all():
            return 0.0
        return float(self.clearance[ij[:, 0], ij[:, 1]].min())

    def shortcut(self, points: np.ndarray, floor: np.ndarray | None = None) -> np.ndarray:
        """String-pulling: from each kept point, jump to the farthest later point that is
        in straight walkable sight (``(K, 2)`` -> ``(K', 2)``, first and last kept); with
        ``floor (K,)`` the segment must also keep the clearance ``min(floor[i..j])``."""
        out = [points[0]]
        i, n = 0, len(points)

        def ok(i: int, j: int) -> bool:
            if not self.segment_walkable(points[i], points[j]):
                return False
            return floor is None or self.segment_clearance(points[i], points[j]) >= float(floor[i : j + 1].min()) - 1e-9

        while i < n - 1:
            j = n - 1
            while j > i + 1 and not ok(i, j):
                j -= 1
            out.append(points[j])
            i = j
        return np.asarray(out)

    # ------------------------------------------------------------------ pictures
    def to_image(self, paths: Sequence[Path] = (), points: Sequence[Sequence[float]] = ()) -> np.ndarray:
        """``(gy, gx, 3) uint8`` top-down picture, north (+y) up, x to the right: walkable
        white, free but too close to obstacles light orange, obstacles on the floor dark
        red, no floor grey; ``paths`` drawn blue, ``points`` green. Use :attr:`extent` for
        axes in metres."""
        img = np.full(self.shape + (3,), (90, 90, 90), np.uint8)
        img[self.support & ~self.free] = (150, 40, 40)
        img[self.free] = (250, 205, 150)
        img[self.walkable] = (255, 255, 255)
        for path in paths:
            for a, b in zip(path.waypoints[:-1], path.waypoints[1:]):
                n = max(2, int(np.linalg.norm(b - a) / (0.5 * self.cell)) + 1)
                self._paint(img, np.linspace(a, b, n), (30, 80, 220))
        self._paint(img, np.asarray(points, float).reshape(-1, 2), (20, 170, 40))
        return np.ascontiguousarray(img.transpose(1, 0, 2)[::-1])

    def _paint(self, img: np.ndarray, xy: np.ndarray, rgb: tuple[int, int, int]) -> None:
        ij = self.cell_of(xy)
        ij = ij[self._inside(ij)]
        img[ij[:, 0], ij[:, 1]] = rgb


def _clearance(free: np.ndarray, cell: float) -> np.ndarray:
    """``(gx, gy) float32`` distance from each free cell centre to the nearest non-free
    cell's square (off the grid counts as non-free), metres; 0 off the free area. The
    nearest cell is the one whose centre is nearest (Euclidean distance transform)."""
    padded = np.pad(free, 1)
    _, (fi, fj) = ndimage.distance_transform_edt(padded, return_indices=True)
    ii, jj = np.indices(padded.shape)
    dx = np.maximum(np.abs(fi - ii) - 0.5, 0.0)
    dy = np.maximum(np.abs(fj - jj) - 0.5, 0.0)
    return np.where(padded, np.hypot(dx, dy) * cell, 0.0)[1:-1, 1:-1].astype(np.float32)


def _dedupe(pts: np.ndarray) -> np.ndarray:
    keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9])
    return pts[keep]


def astar(walkable: np.ndarray, start: tuple[int, int], goal: tuple[int, int],
          penalty: np.ndarray | None = None) -> list[tuple[int, int]] | None:
    """Cheapest 8-connected path of cells from ``start`` to ``goal`` on ``walkable`` (A*).

    Straight steps cost 1, diagonal ones sqrt(2), times ``1 + penalty[cell entered]`` when
    ``penalty (gx, gy) >= 0`` is given; a diagonal step needs both cells it cuts past to be
    walkable. The heuristic is the octile distance (admissible and consistent),
    ties broken toward the goal, so the result is deterministic. Returns the cells from
    ``start`` to ``goal`` inclusive, or None when there is no path.
    """
    gx, gy = walkable.shape
    if not (walkable[start] and walkable[goal]):
        return None

    def h(i: int, j: int) -> float:
        dx, dy = abs(i - goal[0]), abs(j - goal[1])
        return (dx + dy) + (_SQRT2 - 2.0) * min(dx, dy)

    cost = np.full((gx, gy), np.inf)
    parent = np.full((gx, gy, 2), -1, np.int64)
    cost[start] = 0.0
    heap = [(h(*start), 0.0, 0.0, start)]  # (f, -g: ties toward the goal, g, cell)
    while heap:
        _, _, g, (i, j) = heapq.heappop(heap)
        if (i, j) == goal:
            break
        if g > cost[i, j]:
            continue
        for di, dj, step in _NEIGHBOURS:
            a, b = i + di, j + dj
            if not (0 <= a < gx and 0 <= b < gy) or not walkable[a, b]:
                continue
            if di and dj and not (walkable[i + di, j] and walkable[i, j + dj]):
                continue
            ng = g + step * (1.0 + (0.0 if penalty is None else float(penalty[a, b])))
            if ng < cost[a, b] - 1e-12:
                cost[a, b] = ng
                parent[a, b] = (i, j)
                heapq.heappush(heap, (ng + h(a, b), -ng, ng, (a, b)))
    if not np.isfinite(cost[goal]):
        return None
    out = [goal]
    while out[-1] != start:
        out.append(tuple(int(v) for v in parent[out[-1]]))
    return out[::-1]


class Navigator:
    """Walkable maps of one scene for every agent radius, built on first use; plans prefer
    the loose map, then tighter ones (the official fallback order).

    Args:
        occ: the scene's occupancy.
        config: navigation numbers.
    """

    def __init__(self, occ: SceneOccupancy, config: NavigationConfig = DEFAULT_NAVIGATION):
        self.occ = occ
        self.config = config
        self.floor_z = floor_height(occ, config)
        self._maps: dict[str, WalkableMap] = {}

    def map(self, radius: str = "loose") -> WalkableMap:
        if radius not in self._maps:
            self._maps[radius] = WalkableMap.from_occupancy(self.occ, radius, self.config, floor_z=self.floor_z)
        return self._maps[radius]

    def plan(self, start_xy: Sequence[float], goal_xy: Sequence[float], speed: float | None = None) -> Path:
        """:meth:`WalkableMap.plan` on the loosest map that reaches the goal about as close
        as the tightest one does.

        A map's goal may snap farther than a tighter map's only by the difference of their
        radii (plus a cell diagonal): then it is the same spot seen by a wider agent. A
        larger gap means the looser agent does not fit through to the goal's region, and a
        tighter map is taken. Raises the tightest map's error when no map has a path.
        """
        plans: list[tuple[float, Path]] = []
        error: SSOMotionError | None = None
        for name in self.config.radii:
            walk = self.map(name)
            try:
                plans.append((walk.radius, walk.plan(start_xy, goal_xy, speed)))
            except SSOMotionError as e:
                error = e
        if not plans:
            assert error is not None
            raise error
        r_min = min(r for r, _ in plans)
        snap_min = min(p.goal_snap for _, p in plans)
        for r, path in plans:
            if path.goal_snap <= snap_min + (r - r_min) + math.sqrt(2) * self.occ.voxel_size + 1e-9:
                return path
        return plans[-1][1]  # not reached: the tightest plan passes its own test

    def is_walkable(self, xy: np.ndarray, radius: str = "loose") -> np.ndarray:
        return self.map(radius).is_walkable(xy)

    def can_reach(self, from_xy: Sequence[float], xy: Sequence[float], reach: float = 0.3) -> bool:
        """Whether a body at ``from_xy`` can walk to the spot ``xy`` (world ``(2,)``) and stand
        there: on some map (loose first), the floor reachable from ``from_xy`` (its nearest
        walkable cell, however far: a caller may give only the side it comes from) comes within
        ``reach`` m of ``xy`` and the straight way from there is walkable on the tightest
        map (what :meth:`extend_to` adds to a path). A spot in a gap that furniture closes
        off is not reachable, however narrow an agent would fit in it."""
        xy = np.asarray(xy, float)[:2]
        tight = self.map(list(self.config.radii)[-1])
        for name in self.config.radii:
            walk = self.map(name)
            start, _ = walk.nearest(from_xy)  # from_xy may be off the floor: a direction the body comes from
            near, gap = walk.nearest(xy, walk.region(start))
            if gap <= reach and tight.segment_walkable(near, xy):
                return True
        return False

    def extend_to(self, path: Path, xy: Sequence[float]) -> Path:
        """``path`` with the exact spot ``xy`` (world ``(2,)``) as its last waypoint, when its
        goal snapped off it (a looser map's agent stands farther from furniture than a tight
        spot beside a seat) and the straight way from its goal to ``xy`` is walkable on the
        tightest map, which the extended path is then labelled with (every part of it is
        walkable there); ``path`` itself otherwise."""
        xy = np.asarray(xy, float)[:2]
        if np.linalg.norm(path.goal - xy) < 1e-9:
            return path
        name = list(self.config.radii)[-1]
        if not self.map(name).segment_walkable(path.goal, xy):
            return path
        return Path(np.concatenate([path.waypoints, xy[None]]), path.speed, name, path.goal_requested)


#: m of free floor around a default start: a standing body's half width with its arms.
START_CLEARANCE = 0.3


def default_start(occ: SceneOccupancy, name: str, navigator: "Navigator | None" = None) -> tuple[float, float, float] | None:
    """Where a body starts in a scene when nobody says, ``(x, y, heading degrees)``: the demo
    room's stand pose (:data:`~ssomotion.scene.rooms.DEMO_STAND_POSE`) in the scene named
    ``demo_room``, else :func:`standing_spot` facing heading 0; None when the scene has no
    walkable floor. The one default start of ``ssomotion synthesize``, the viewer and the
    demo."""
    if name == "demo_room":
        from ssomotion.scene.rooms import DEMO_STAND_POSE

        return tuple(float(v) for v in DEMO_STAND_POSE)
    xy = standing_spot(occ, navigator)
    return None if xy is None else (xy[0], xy[1], 0.0)


def standing_spot(occ: SceneOccupancy, navigator: "Navigator | None" = None,
                  clearance: float = START_CLEARANCE) -> tuple[float, float] | None:
    """Where a body starts when nobody says: the floor cell nearest the scene's centre with
    ``clearance`` metres of free floor around it (a walkable map of that radius), else the
    nearest cell of the loose map; None when the scene has no walkable floor. The one
    default start of ``ssomotion synthesize`` and the viewer."""
    nav = navigator if navigator is not None else Navigator(occ)
    centre = occ.min_bound[:2] + occ.grid_size[:2] * occ.voxel_size / 2
    for radius in (clearance, "loose"):
        walk = nav.map(radius)
        if walk.walkable.any():
            xy, _ = walk.nearest(centre)
            return float(xy[0]), float(xy[1])
    return None

