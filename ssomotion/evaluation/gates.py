"""The synthesis quality gates: a pass / fail check of a checkpoint on the demo room and
seeded cluttered rooms (the Synthesis issue's section 4).

Walks must end within 0.05 m of their goal with foot contact >= 0.9 and locomotion
penetration >= 0.95; sits must end with the pelvis on the seat -- over the episode's seat
surface or within 0.05 m of it in the horizontal plane (``surface_dist``; the pelvis joint
sits ~0.1 m above the seat, so a 3-D distance would measure the body's build, and a distance
to the seat's centre would measure where on the seat the planner puts the pelvis: against
the back-rest) -- and a penetration mean <= 2 (DIMOS units). The episodes are ordinary benchmark episodes
(:mod:`ssomotion.evaluation.episodes`): per room one walk between two walkable points on
opposite sides of an object and one sit on the room's first seat, plus the same on the demo
room; ``ssomotion evaluate gates`` runs them with the evaluation runner (mean over samples)
and scores the aggregates here.
"""

from __future__ import annotations

import operator
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from ssomotion.evaluation.episodes import (
    DEFAULT_INTERACTION,
    DEFAULT_LOCOMOTION,
    EpisodeSet,
    FootprintWalkable,
    SceneSpec,
    scene_episodes,
)

#: Room seeds of the gate rooms (disjoint from the benchmark's 90_000 + k and the corpus').
GATE_ROOM_SEEDS: tuple[int, ...] = tuple(80_000 + k for k in range(20))


@dataclass(frozen=True)
class Gate:
    """One threshold on one aggregated metric of one task."""

    task: str
    metric: str
    op: str  # "<=" or ">="
    threshold: float
    what: str

    def passes(self, value: float) -> bool:
        return bool({"<=": operator.le, ">=": operator.ge}[self.op](value, self.threshold))


GATES: tuple[Gate, ...] = (
    Gate("locomotion", "last_dist", "<=", 0.05, "walks end within 0.05 m of the goal"),
    Gate("locomotion", "contact", ">=", 0.9, "foot contact score"),
    Gate("locomotion", "pene", ">=", 0.95, "locomotion penetration score"),
    Gate("sit", "surface_dist", "<=", 0.05, "sits end with the pelvis on the seat (m, xy)"),
    Gate("sit", "pene_mean", "<=", 2.0, "sit penetration mean (DIMOS units)"),
)


def gate_episodes(room_seeds: Sequence[int] = GATE_ROOM_SEEDS, seed: int = 0, demo: bool = True) -> dict[str, EpisodeSet]:
    """``{"locomotion": ..., "sit": ...}``: per room (the demo room first, then the seeded
    cluttered rooms) one walk and one sit on its first seat with a walkable start."""
    specs = ([SceneSpec("demo_room")] if demo else []) + [SceneSpec("cluttered_room", seed=int(s)) for s in room_seeds]
    walks, sits = [], []
    for spec in specs:
        scene = spec.build()
        walkable = FootprintWalkable.of(scene, DEFAULT_LOCOMOTION.agent_radius)
        sets = scene_episodes(scene, spec, walkable, pairs=1, seed=seed)
        walks += list(sets["locomotion"].episodes)
        if "sit" in sets:
            sits.append(sets["sit"].episodes[0])
    params = {"generator": "gate_episodes", "room_seeds": [int(s) for s in room_seeds], "demo": demo, "seed": seed}
    return {"locomotion": EpisodeSet("locomotion", tuple(walks), {**params, "radius": DEFAULT_LOCOMOTION.agent_radius}),
            "sit": EpisodeSet("sit", tuple(sits), {**params, "radius": DEFAULT_INTERACTION.agent_radius})}


def check_gates(results: Mapping[str, Mapping[str, Any]], gates: Sequence[Gate] = GATES) -> list[dict[str, Any]]:
    """Score aggregated results (``{task: {metric: value}}``, as in ``results.json``) against
    the gates: one row per gate with ``value`` (None when the task was not run) and ``passed``."""
    rows = []
    for g in gates:
        value = results.get(g.task, {}).get(g.metric)
        rows.append({"task": g.task, "metric": g.metric, "op": g.op, "threshold": g.threshold, "what": g.what,
                     "value": None if value is None else float(value),
                     "passed": None if value is None else g.passes(float(value))})
    return rows


def gates_markdown(rows: Sequence[Mapping[str, Any]], header: str = "") -> str:
    """The gate rows as a markdown table."""
    lines = [header, "", "| task | metric | gate | ours | passed |", "|---|---|---|---|---|"] if header else \
        ["| task | metric | gate | ours | passed |", "|---|---|---|---|---|"]
    for r in rows:
        value = "n/a" if r["value"] is None else f"{r['value']:.3f}"
        passed = "n/a" if r["passed"] is None else ("yes" if r["passed"] else "**no**")
        lines.append(f"| {r['task']} | {r['metric']} ({r['what']}) | {r['op']} {r['threshold']:g} | {value} | {passed} |")
    return "\n".join(lines) + "\n"


__all__ = ["GATES", "GATE_ROOM_SEEDS", "Gate", "gate_episodes", "check_gates", "gates_markdown"]
