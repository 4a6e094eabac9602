"""The paper's numbers (SSOMotion, AAAI 2026) and what each metric means.

Every value here is QUOTED FROM THE PAPER and was measured ON THE PAPER'S BENCHMARK (DIMOS's
cluttered ShapeNet rooms, its 10 ShapeNet seats, the HUMANISE test split), not on the
procedural benchmark of :mod:`ssomotion.evaluation.episodes`; reports print them beside our
numbers for orientation only. Source tables: ``tab:locomotion``, ``tab:interaction`` and
``tab:prediction`` of ``ssomotion-aaai2026.tex`` (the facts file repeats the SSOMotion,
DIMOS and OmniControl rows).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Mapping

#: How the paper's numbers are labelled wherever they are shown.
PAPER_NOTE = "quoted from the paper, on the paper's benchmark"
PAPER_BENCHMARKS: Mapping[str, str] = MappingProxyType({
    "locomotion": "DIMOS cluttered ShapeNet rooms",
    "sit": "DIMOS's 10 ShapeNet objects",
    "lie": "DIMOS's 10 ShapeNet objects",
    "prediction": "HUMANISE test split",
})


@dataclass(frozen=True)
class MetricInfo:
    """One reported metric.

    Attributes:
        label: column title.
        unit: ``m``, ``s``, ``m`` (sum over vertices), or ``""``.
        higher_is_better: the arrow of the paper's table.
        paper_column: the paper's column name (None when the paper does not report it).
    """

    label: str
    unit: str
    higher_is_better: bool
    paper_column: str | None = None


METRICS: Mapping[str, MetricInfo] = MappingProxyType({
    "min_dist": MetricInfo("dist", "m", False, "avg. dist"),
    "last_dist": MetricInfo("last dist", "m", False),
    "success": MetricInfo("success", "", True),
    "contact": MetricInfo("contact", "", True, "ft. cont"),
    "pene": MetricInfo("loco pene", "", True, "loco. pene"),
    "pene_all": MetricInfo("all-inside frames", "", True),
    "pene_foot": MetricInfo("feet-inside frames", "", True),
    "time": MetricInfo("time", "s", False, "time"),
    "pene_mean": MetricInfo("pene mean", "m", False, "pene. mean"),
    "pene_max": MetricInfo("pene max", "m", False, "pene. max"),
    "goal_dist": MetricInfo("goal dist", "m", False, "Goal Dist."),
    "mpjpe": MetricInfo("MPJPE", "m", False, "MPJPE"),
    "mpvpe": MetricInfo("MPVPE", "m", False, "MPVPE"),
})

#: The metrics each task reports, in table order (the ``results.json`` contract).
TASK_METRICS: Mapping[str, tuple[str, ...]] = MappingProxyType({
    "locomotion": ("min_dist", "success", "contact", "pene", "time"),
    "sit": ("time", "pene_mean", "pene_max"),
    "lie": ("time", "pene_mean", "pene_max"),
    "prediction": ("mpjpe", "mpvpe", "goal_dist"),
})


@dataclass(frozen=True)
class PaperRow:
    """One row of one of the paper's tables.

    Attributes:
        system: method name as printed.
        task: ``locomotion`` / ``sit`` / ``lie`` / ``prediction``.
        metrics: our metric name -> value (the paper's "avg. dist" is our ``min_dist``: the
            official script reports the minimum over frames of the distance to the goal).
        table: the LaTeX label of its table.
        decimals: the decimals the table prints.
    """

    system: str
    task: str
    metrics: Mapping[str, float]
    table: str
    decimals: int = 2


def _rows(task: str, table: str, names: tuple[str, ...], rows: dict[str, tuple[float, ...]], decimals: int = 2) -> tuple[PaperRow, ...]:
    return tuple(PaperRow(system, task, MappingProxyType(dict(zip(names, vals))), table, decimals) for system, vals in rows.items())


_LOCO = ("min_dist", "contact", "pene", "time")
_INTER = ("time", "pene_mean", "pene_max")

#: Every row of the paper's result tables (units: metres, seconds; pene mean / max are sums
#: of |SDF| over body vertices, metres).
PAPER_ROWS: tuple[PaperRow, ...] = (
    _rows("locomotion", "tab:locomotion", _LOCO, {
        "SAMP": (0.14, 0.84, 0.94, 5.97),
        "GAMMA": (0.03, 0.94, 0.94, 3.87),
        "DIMOS": (0.04, 0.99, 0.95, 6.43),
        "OmniControl": (0.04, 0.76, 0.93, 2.43),
        "SSOMotion": (0.02, 0.90, 0.95, 3.60),
    })
    + _rows("sit", "tab:interaction", _INTER, {
        "SAMP": (8.63, 11.91, 45.22),
        "DIMOS": (4.09, 1.91, 10.61),
        "SSOMotion": (3.45, 1.83, 6.78),
    })
    + _rows("lie", "tab:interaction", _INTER, {
        "SAMP": (12.55, 44.77, 238.81),
        "DIMOS": (4.20, 9.90, 44.61),
        "SSOMotion": (3.69, 5.74, 40.48),
    })
    + _rows("prediction", "tab:prediction", ("mpjpe", "mpvpe", "goal_dist"), {
        "SSOMotion": (0.095, 0.118, 0.045),
    }, decimals=3)
)  # fmt: skip

#: The paper's own method, as named in :data:`PAPER_ROWS`.
PAPER_SYSTEM = "SSOMotion"


def paper_rows(task: str) -> tuple[PaperRow, ...]:
    """The paper's rows of ``task`` in table order."""
    return tuple(r for r in PAPER_ROWS if r.task == task)


def paper_value(task: str, metric: str, system: str = PAPER_SYSTEM) -> float | None:
    """One number of the paper's tables, or None when it does not report it."""
    for r in PAPER_ROWS:
        if r.task == task and r.system == system:
            return r.metrics.get(metric)
    return None
