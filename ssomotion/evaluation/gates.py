"""The synthesis quality gates: pass / fail checks that score the whole motion, every frame
of every sample, in rooms the model never saw.

**Episodes** (:func:`gate_episodes`):

* rooms: the demo room, procedural cluttered rooms (seeds :data:`GATE_ROOM_SEEDS`, disjoint
  from the corpus' 0.. / 10_000.. and the benchmark's 90_000..), single-object rooms (a
  free-standing stool, armless chair, armchair, sofa and bed) and cluttered rooms written to
  the PROX layout with per-vertex labels only (:data:`GATE_PROX_SEEDS`, no instances: the
  planner finds their seats in the SSO) and loaded back from those files;
* per room one walk between two walkable points on opposite sides of an object, up to
  :data:`SITS_PER_ROOM` sits, approached in turn from the seat's front, side and back
  (:data:`APPROACHES`), and one lie-down when the room has a bed or sofa to lie on.

**Figures** come from :mod:`ssomotion.evaluation.whole_motion` (per sample), **gates** are
:class:`Gate`: a per-sample check that every sample (or a share of them) must pass, or a
check of the mean. The acceleration bound, 15 m/s^2, is met by the training data's walks,
sits and lie-downs (``scripts/pelvis_bounds.py``: synthetic clips max 11.8 m/s^2, CMU walks
11.4; the DeepMimic clips, runs and cartwheels, reach 34.8). The lean bound, 20 degrees back
from the vertical in any walk or sit frame, is well above the training data's (walks 1.5,
sits 5.9: people sit down leaning forward) and leaves room for a reclined backrest; a body
that falls back onto the seat like a plank fails it. The foot-slide bound, 0.15 m of a flat
foot gliding over the floor while sitting down, is far above the synthetic sits' (under
0.01 m, stepping back to the seat included); the shipped model's sits glided 0.19-0.46 m
(10th-90th percentile of the 2026-12-24 gate run at e51c3fd, worst 1.0: the feet skated in
under the knees as the pelvis landed), which a person watching sees. The foot-speed bound,
7 m/s for any ankle or toe-base joint in any frame, is above the synthetic walks' swing
(peak 5.4) and catches a foot that jumps across the floor between two frames (a
pelvis-only speed gate does not).
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from ssomotion.body.heading import heading_towards
from ssomotion.data.checks import ACC_BOUND, FOOT_SPEED_BOUND, LEAN_BOUND, SPEED_BOUND
from ssomotion.errors import SSOMotionError, ValueRangeError
from ssomotion.evaluation.episodes import (
    DEFAULT_INTERACTION,
    DEFAULT_LOCOMOTION,
    EpisodeSet,
    InteractionEpisode,
    sample_locomotion_pairs,
)
from ssomotion.evaluation.scenes import SceneSpec, _floor_bounds, object_anchors
from ssomotion.evaluation.walkability import FootprintWalkable, WalkableRaster

#: Procedural room seeds of the gate rooms (disjoint from the corpus' and the benchmark's).
GATE_ROOM_SEEDS: tuple[int, ...] = tuple(80_000 + k for k in range(40))
#: Cluttered rooms written to PROX PLY with labels only and loaded back.
GATE_PROX_SEEDS: tuple[int, ...] = tuple(81_000 + k for k in range(20))
#: (category, build seed) of the single-object rooms: free-standing pieces.
GATE_SINGLE: tuple[tuple[str, int], ...] = (("stool", 11), ("chair", 12), ("armchair", 13), ("sofa", 14), ("bed", 15))
#: Approach sectors (degrees between the seat's front and the start's direction from it).
APPROACHES: Mapping[str, tuple[float, float]] = {"front": (0.0, 40.0), "side": (60.0, 120.0), "behind": (140.0, 180.0)}
SITS_PER_ROOM = 3
#: The default run: demo room + 16 cluttered + 5 single-object + 8 PROX-file rooms = 30.
DEFAULT_ROOMS, DEFAULT_PROX_ROOMS = 16, 8


@dataclass(frozen=True)
class Gate:
    """One check of one figure of one task.

    ``kind`` ``"each"``: every sample that has the figure must satisfy ``op threshold``
    (``"in"``: lie in ``[threshold, high]``), or at least ``share`` of them; ``"mean"``:
    the mean over samples must.
    """

    task: str
    metric: str
    op: str  # "<=", ">=", "in"
    threshold: float
    what: str
    kind: str = "each"
    share: float = 1.0
    high: float | None = None

    def ok(self, v: np.ndarray) -> np.ndarray:
        if self.op == "in":
            return (v >= self.threshold) & (v <= float(self.high))
        return {"<=": operator.le, ">=": operator.ge}[self.op](v, self.threshold)

    def rule(self) -> str:
        r = f"in [{self.threshold:g}, {self.high:g}]" if self.op == "in" else f"{self.op} {self.threshold:g}"
        if self.kind == "mean":
            return f"mean {r}"
        return f"{r}, {'every sample' if self.share >= 1 else f'{100 * self.share:g} % of samples'}"

    def worst(self, v: np.ndarray) -> float:
        """The sample farthest from passing."""
        if self.op == "<=":
            return float(v.max())
        if self.op == ">=":
            return float(v.min())
        mid = 0.5 * (self.threshold + float(self.high))
        return float(v[np.argmax(np.abs(v - mid))])


def _every_frame(task: str, depth: float) -> tuple[Gate, ...]:
    upright = () if task == "lie" else (
        Gate(task, "lean_back_max", "<=", LEAN_BOUND, "trunk leaning back from the vertical, any frame (deg)"),)
    return (
        *upright,
        Gate(task, "depth_objects", "<=", depth, "worst vertex depth into furniture and walls, any frame (m)"),
        Gate(task, "depth_floor", "<=", 0.05, "worst vertex depth under the floor, any frame (m)"),
        Gate(task, "speed_max", "<=", SPEED_BOUND, "pelvis speed, any frame (m/s)"),
        Gate(task, "acc_max", "<=", ACC_BOUND, "pelvis acceleration, any frame (m/s^2)"),
        Gate(task, "foot_speed_max", "<=", FOOT_SPEED_BOUND, "fastest foot joint, any frame (m/s)"),
        Gate(task, "timeout", "<=", 0.0, "no round-cap timeout", share=0.95),
    )


GATES: tuple[Gate, ...] = (
    Gate("locomotion", "last_dist", "<=", 0.05, "walks end near the goal (m)", kind="mean"),
    Gate("locomotion", "contact", ">=", 0.9, "foot contact score", kind="mean"),
    *_every_frame("locomotion", 0.10),
    Gate("sit", "facing_err", "<=", 20.0, "final facing vs the seat's front (deg)"),
    Gate("sit", "over_surface", ">=", 1.0, "final pelvis over the seat polygon"),
    Gate("sit", "pelvis_height", "in", 0.05, "final pelvis above the seat surface (m)", high=0.25),
    Gate("sit", "task_time", "<=", 4.0, "sit time from arrival at the approach pose (s)", kind="mean"),
    Gate("sit", "foot_slide", "<=", 0.15, "a flat foot gliding over the floor while sitting down (m)"),
    *_every_frame("sit", 0.10),
    Gate("lie", "over_surface", ">=", 1.0, "final pelvis over the bed"),
    Gate("lie", "final_depth", "<=", 0.05, "final frame's depth into furniture (m)"),
    *_every_frame("lie", 0.15),
)


# =========================================================================== episodes
def _angle(v: np.ndarray) -> float:
    return math.atan2(float(v[1]), float(v[0]))


def approach_start(target: Sequence[float], front: Sequence[float] | None, sector: tuple[float, float], walkable,
                   raster: WalkableRaster, rng: np.random.Generator, config=DEFAULT_INTERACTION):
    """A start ``((x, y), heading)`` ``min_dist..max_dist`` from the target whose direction
    from it makes an angle in ``sector`` (degrees) with the seat's ``front`` (any direction
    when ``front`` is None), on walkable floor of the largest region, facing the target;
    None when none is found."""
    t = np.asarray(target, float)[:2]
    base = _angle(np.asarray(front, float)) if front is not None else 0.0
    lo, hi = (0.0, 180.0) if front is None else sector
    biggest = raster.largest_region()
    for _ in range(config.max_tries):
        r = math.sqrt(rng.uniform(config.min_dist**2, config.max_dist**2))
        a = base + math.radians(rng.uniform(lo, hi)) * rng.choice([-1.0, 1.0])
        p = t + r * np.array([math.cos(a), math.sin(a)])
        if walkable(p[None])[0] and raster.region_of(p[None])[0] == biggest:
            return (round(float(p[0]), 6), round(float(p[1]), 6)), round(heading_towards(p, t), 6)
    return None


def _room_specs(rooms: int, prox_rooms: int, room_dir: Path | None) -> list[tuple[SceneSpec, Any]]:
    """``[(spec, ground-truth scene)]``: the scene the episodes are drawn on (for PROX-file
    rooms the procedural room that was written, whose annotations the file lacks)."""
    from ssomotion.scene.loaders import save_prox
    from ssomotion.scene.rooms import cluttered_room

    out = [(SceneSpec("demo_room"), None)]
    out += [(SceneSpec("cluttered_room", seed=s), None) for s in GATE_ROOM_SEEDS[:rooms]]
    out += [(SceneSpec("single_object", seed=s, category=c, yaw=0.3 * s), None) for c, s in GATE_SINGLE]
    if prox_rooms:
        if room_dir is None:
            raise ValueRangeError(f"{prox_rooms} PROX-file gate rooms need a folder to be written to (room_dir)")
        for s in GATE_PROX_SEEDS[:prox_rooms]:
            truth = cluttered_room(s)
            path = save_prox(truth, Path(room_dir) / "prox", f"gate_{s}")
            out.append((SceneSpec("file", path=str(Path(path).resolve()), format="prox-e"), truth))
    return [(spec, truth if truth is not None else spec.build()) for spec, truth in out]


def _category(scene, anchor, file_room: bool) -> str:
    """The episode's category: the object's, or in a PROX file room (no objects) the class
    its label is written as, which names the seat the planner finds in the SSO."""
    if not file_room:
        return anchor.category
    from ssomotion.scene.loaders import prox_class

    obj = next(o for o in scene.objects if o.instance == anchor.instance)
    return prox_class(scene.vocabulary.names[obj.label])


def _interactions(spec: SceneSpec, scene, file_room: bool, rng: np.random.Generator) -> list[InteractionEpisode]:
    walk = FootprintWalkable.of(scene, DEFAULT_INTERACTION.agent_radius)
    bounds = _floor_bounds(scene)
    raster = WalkableRaster.of(walk, bounds[0], bounds[1], DEFAULT_INTERACTION.cell)
    out: list[InteractionEpisode] = []
    seats = object_anchors(scene, "seat")
    sectors = list(APPROACHES.items())
    for k in range(min(SITS_PER_ROOM, 3 * len(seats))):
        a = seats[k % len(seats)]
        name, sector = sectors[k % len(sectors)]
        start = approach_start(a.target, a.facing, sector, walk, raster, rng)
        if start is None:
            continue
        poly = _polygon(scene, a, "seat")
        out.append(InteractionEpisode(f"sit/{spec.name}/{k:02d}-{name}", spec, "sit", -1 if file_room else a.instance,
                                      _category(scene, a, file_room), a.target, a.facing, *start, polygon=poly))
    beds = sorted(object_anchors(scene, "lie"), key=lambda a: a.category != "bed")
    if beds:
        a = beds[0]
        start = approach_start(a.target, None, (0.0, 180.0), walk, raster, rng)
        if start is not None:
            out.append(InteractionEpisode(f"lie/{spec.name}/00", spec, "lie", -1 if file_room else a.instance,
                                          _category(scene, a, file_room), a.target, a.facing, *start, polygon=_polygon(scene, a, "lie")))
    return out


def _polygon(scene, anchor, kind: str):
    obj = next(o for o in scene.objects if o.instance == anchor.instance)
    t = np.asarray(anchor.target, float)[:2]
    polys = [np.asarray(s["polygon"], float) for s in obj.surfaces if s.get("kind") == kind]
    best = min(polys, key=lambda p: float(np.linalg.norm(p.mean(0) - t)))
    return tuple((round(float(x), 6), round(float(y), 6)) for x, y in best)


def gate_episodes(rooms: int = DEFAULT_ROOMS, prox_rooms: int = DEFAULT_PROX_ROOMS, room_dir: Path | None = None,
                  seed: int = 0) -> dict[str, EpisodeSet]:
    """``{"locomotion", "sit", "lie"}`` episode sets of the gate rooms (module docstring):
    ``rooms`` cluttered rooms and ``prox_rooms`` PROX-file rooms (written under ``room_dir``)
    besides the demo room and the single-object rooms."""
    walks, inter = [], []
    for spec, scene in _room_specs(rooms, prox_rooms, room_dir):
        rng = np.random.default_rng([seed, len(walks), 13])
        walk = FootprintWalkable.of(scene, DEFAULT_LOCOMOTION.agent_radius)
        try:
            walks += sample_locomotion_pairs(spec, object_anchors(scene), walk, _floor_bounds(scene), rng, 1,
                                             DEFAULT_LOCOMOTION)
        except SSOMotionError:  # a room too small for a walk pair still gives its interactions
            pass
        inter += _interactions(spec, scene, spec.kind == "file", rng)
    params = {"generator": "gate_episodes", "rooms": rooms, "prox_rooms": prox_rooms, "seed": seed}
    sets = {"locomotion": EpisodeSet("locomotion", tuple(walks), params)}
    for action in ("sit", "lie"):
        sets[action] = EpisodeSet(action, tuple(e for e in inter if e.action == action), params)
    return sets


# =========================================================================== checks
def check_gates(samples: Mapping[str, Sequence[Mapping[str, float]]], gates: Sequence[Gate] = GATES) -> list[dict[str, Any]]:
    """Score per-sample figures ``{task: [sample metrics, ...]}`` against the gates: one row
    per gate with ``value`` (the worst sample, or the mean), ``share`` of samples passing,
    ``n`` samples with the figure and ``passed`` (None when no sample has it)."""
    rows = []
    for g in gates:
        v = np.array([float(s[g.metric]) for s in samples.get(g.task, ()) if s.get(g.metric) is not None], float)
        row: dict[str, Any] = {"task": g.task, "metric": g.metric, "rule": g.rule(), "what": g.what, "n": int(len(v)),
                               "value": None, "share": None, "passed": None}
        if len(v):
            ok = g.ok(v)
            row["share"] = float(ok.mean())
            if g.kind == "mean":
                row["value"] = float(v.mean())
                row["passed"] = bool(g.ok(np.array([v.mean()]))[0])
            else:
                row["value"] = g.worst(v)
                row["passed"] = bool(ok.mean() >= g.share - 1e-12)
        rows.append(row)
    return rows


def gates_markdown(rows: Sequence[Mapping[str, Any]], header: str = "") -> str:
    """The gate rows as a markdown table (failing rows in bold)."""
    lines = ([header, ""] if header else []) + ["| task | figure | gate | worst / mean | samples passing | passed |",
                                                 "|---|---|---|---|---|---|"]
    for r in rows:
        value = "n/a" if r["value"] is None else f"{r['value']:.3f}"
        share = "n/a" if r["share"] is None else f"{100 * r['share']:.0f} % of {r['n']}"
        passed = "n/a" if r["passed"] is None else ("yes" if r["passed"] else "**no**")
        lines.append(f"| {r['task']} | {r['metric']} ({r['what']}) | {r['rule']} | {value} | {share} | {passed} |")
    return "\n".join(lines) + "\n"


__all__ = ["GATES", "GATE_ROOM_SEEDS", "GATE_PROX_SEEDS", "APPROACHES", "ACC_BOUND", "LEAN_BOUND", "Gate", "approach_start",
           "gate_episodes", "check_gates", "gates_markdown"]
