"""Evaluation reports: ``results.json``, ``results.md``, per-metric bar charts and top-down
locomotion maps. Every writer is atomic (a failed run leaves no half-written file).

``results.json`` (format :data:`RESULTS_FORMAT`)::

    {
      "format": "ssomotion-results-1",
      "benchmark": {"version": "ssomotion-bench-1", "digests": {"locomotion": "...", ...}},
      "locomotion": {"min_dist", "success", "contact", "pene", "time", ...extra metrics},
      "sit": {"time", "pene_mean", "pene_max", ...}, "lie": {...},
      "prediction": {"mpjpe", "mpvpe", "goal_dist", ...},
      "aggregation": {"locomotion": "best", ..., "prediction": "mean"},
      "samples": {"locomotion": {"episodes": 50, "samples": 500, "selection": "..."}, ...},
      "ablations": {"<name>": {<the same task / aggregation / samples blocks>}, ...},
      "meta": {...}
    }

A task block holds numbers only (``null`` where a metric could not be computed); a task
that was not run is left out. ``results.md`` puts our rows beside the paper's, marked as
quoted from the paper on the paper's benchmark.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ssomotion.conventions import FPS
from ssomotion.errors import ValueRangeError
from ssomotion.evaluation.episodes import BENCHMARK_VERSION, TASKS, EpisodeSet, LocomotionEpisode
from ssomotion.evaluation.metrics import AGGREGATIONS
from ssomotion.evaluation.reference import METRICS, PAPER_BENCHMARKS, PAPER_NOTE, PAPER_SYSTEM, TASK_METRICS, paper_rows, paper_value
from ssomotion.evaluation.scenes import SceneSpec
from ssomotion.evaluation.walkability import FootprintWalkable, WalkableRaster
from ssomotion.io import atomic_path, save_json, save_text
from ssomotion.scene.scene import Scene

RESULTS_FORMAT = "ssomotion-results-1"
TASK_TITLES: Mapping[str, str] = {
    "locomotion": "Locomotion (scene navigation)", "sit": "Interaction: sit", "lie": "Interaction: lie",
    "prediction": "Motion prediction (30 future frames)",
}
AGGREGATION_WORDS: Mapping[str, str] = {
    "mean": "mean over all samples (DIMOS)", "best": "best sample per episode (official SSOMotion scripts)",
}
#: What a task's numbers mean, printed under its table.
TASK_NOTES: Mapping[str, str] = {
    "locomotion": "dist: minimum over frames of the horizontal distance from the nearest joint to the goal (the "
                  "paper's \"avg. dist\"); success: dist < 0.2 m; contact: DIMOS foot-contact score; loco pene: mean "
                  "fraction of body vertices over walkable floor (tight map); time: frames / 30.",
    "sit": "pene mean / max: per frame, the sum over body vertices of |SDF| inside the object (its own mesh), "
           "metres; then the mean / max over frames. time: frames / 30.",
    "lie": "pene mean / max: as for sit.",
    "prediction": "MPJPE over the 22 body joints, MPVPE over the mesh vertices, goal dist: final predicted "
                  "pelvis to the final ground-truth pelvis; 30 future frames.",
}
#: Agent radius of the walkable map drawn under locomotion paths (the tight map), metres.
MAP_RADIUS = 0.06


# =========================================================================== results.json
def _block(per_task: Mapping[str, Mapping[str, Any]], what: str) -> dict[str, Any]:
    """One results block from ``{task: metrics.aggregate(...) output}``."""
    out: dict[str, Any] = {"aggregation": {}, "samples": {}}
    for task, agg in per_task.items():
        if task not in TASKS:
            raise ValueRangeError(f"{what}: unknown task {task!r}; expected some of {TASKS}")
        if "metrics" not in agg or "aggregation" not in agg:
            raise ValueRangeError(f"{what}: {task} needs 'metrics' and 'aggregation' (use metrics.aggregate)")
        metrics = {k: (None if v is None else float(v)) for k, v in agg["metrics"].items()}
        for k in TASK_METRICS[task]:
            metrics.setdefault(k, None)
        out[task] = metrics
        out["aggregation"][task] = str(agg["aggregation"])
        samples = {"episodes": int(agg.get("num_episodes", 0)), "samples": int(agg.get("num_samples", 0))}
        if agg.get("selection"):
            samples["selection"] = str(agg["selection"])
        out["samples"][task] = samples
    return out


def build_results(main: Mapping[str, Mapping[str, Any]], ablations: Mapping[str, Mapping[str, Mapping[str, Any]]] | None = None,
                  episode_sets: Mapping[str, EpisodeSet] | None = None, meta: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The ``results.json`` object.

    Args:
        main: ``{task: aggregate}`` of the full model, each value the output of
            :func:`ssomotion.evaluation.metrics.aggregate` (``metrics``, ``aggregation``,
            ``num_samples``, ``num_episodes``, ``selection``).
        ablations: ``{name: {task: aggregate}}``.
        episode_sets: the episode sets evaluated (their digests are recorded).
        meta: anything else to record (checkpoint, device, date ...).
    """
    out: dict[str, Any] = {"format": RESULTS_FORMAT}
    digests = {t: s.digest for t, s in (episode_sets or {}).items()}
    versions = {s.version for s in (episode_sets or {}).values()}
    out["benchmark"] = {"version": versions.pop() if len(versions) == 1 else BENCHMARK_VERSION, "digests": digests}
    out.update(_block(main, "results"))
    out["ablations"] = {str(name): _block(block, f"ablation {name!r}") for name, block in (ablations or {}).items()}
    out["meta"] = dict(meta or {})
    validate_results(out)
    return out


def _check_block(block: Mapping[str, Any], what: str) -> None:
    agg = block.get("aggregation")
    if not isinstance(agg, Mapping):
        raise ValueRangeError(f"{what}: 'aggregation' must map task -> mode")
    for task in TASKS:
        if task not in block:
            continue
        metrics = block[task]
        if not isinstance(metrics, Mapping):
            raise ValueRangeError(f"{what}: {task} must be a metric -> number mapping")
        missing = [k for k in TASK_METRICS[task] if k not in metrics]
        if missing:
            raise ValueRangeError(f"{what}: {task} lacks metric(s) {missing}")
        for k, v in metrics.items():
            if v is not None and (not isinstance(v, (int, float)) or not math.isfinite(v)):
                raise ValueRangeError(f"{what}: {task}.{k} must be a finite number or null, got {v!r}")
        if agg.get(task) not in AGGREGATIONS:
            raise ValueRangeError(f"{what}: aggregation of {task} must be one of {AGGREGATIONS}, got {agg.get(task)!r}")


def validate_results(results: Mapping[str, Any]) -> None:
    """Raise :class:`ValueRangeError` unless ``results`` has the ``results.json`` structure."""
    if results.get("format") != RESULTS_FORMAT:
        raise ValueRangeError(f"results: format must be {RESULTS_FORMAT!r}, got {results.get('format')!r}")
    _check_block(results, "results")
    for name, block in results.get("ablations", {}).items():
        _check_block(block, f"ablation {name!r}")


def write_results_json(path: str | Path, results: Mapping[str, Any]) -> Path:
    """Validate and write ``results.json`` (atomic)."""
    validate_results(results)
    return save_json(path, results)


# =========================================================================== results.md
def _fmt(v: float | None, digits: int = 3) -> str:
    return "—" if v is None else f"{v:.{digits}f}"


def _header(task: str) -> tuple[str, str]:
    cols = []
    for k in TASK_METRICS[task]:
        m = METRICS[k]
        cols.append(f"{m.label}{f' ({m.unit})' if m.unit else ''} {'↑' if m.higher_is_better else '↓'}")
    head = "| system | source | " + " | ".join(cols) + " |"
    return head, "|" + "---|" * (len(cols) + 2)


def _our_rows(results: Mapping[str, Any], task: str) -> list[str]:
    blocks = [("ours", "this run", results)] + [
        ("ours [mean]", "this run", b) if n == "ours [mean]" else (f"ours: {n}", "ablation", b)
        for n, b in results.get("ablations", {}).items()
    ]
    rows = []
    for name, source, block in blocks:
        if task not in block:
            continue
        agg = block["aggregation"][task]
        n = block.get("samples", {}).get(task, {})
        count = f", {n['episodes']} episodes / {n['samples']} samples" if n.get("episodes") else ""
        vals = " | ".join(_fmt(block[task].get(k)) for k in TASK_METRICS[task])
        rows.append(f"| {name} | {source} ({agg}{count}) | {vals} |")
    return rows


def results_markdown(results: Mapping[str, Any]) -> str:
    """``results.md``: per task, the paper's rows (marked) and ours, then the plots."""
    validate_results(results)
    bench = results.get("benchmark", {})
    lines = [
        "# SSOMotion evaluation results",
        "",
        f"Our rows: ssomotion's procedural benchmark `{bench.get('version', '?')}`"
        + (" (episode digests: " + ", ".join(f"{t} `{d}`" for t, d in bench.get("digests", {}).items()) + ")" if bench.get("digests") else "")
        + f", at {FPS} fps.",
        "",
        f"Rows whose source says **paper** are {PAPER_NOTE} "
        "(" + "; ".join(f"{t}: {b}" for t, b in PAPER_BENCHMARKS.items()) + "). "
        "They are there for orientation: the scenes, objects and bodies differ, so they are not "
        "comparable number for number with ours.",
        "",
        "Aggregation: " + "; ".join(f"`{k}` = {v}" for k, v in AGGREGATION_WORDS.items()) + ".",
        "",
    ]
    for task in TASKS:
        ours = _our_rows(results, task)
        if not ours:
            continue
        head, rule = _header(task)
        lines += [f"## {TASK_TITLES[task]}", "", head, rule]
        for r in paper_rows(task):
            vals = " | ".join(_fmt(r.metrics.get(k), r.decimals) for k in TASK_METRICS[task])
            lines.append(f"| {r.system} | paper ({PAPER_NOTE}; {r.table}) | {vals} |")
        lines += ours
        extra = sorted(set(results.get(task, {})) - set(TASK_METRICS[task]))
        if extra:
            lines += ["", "Further metrics of this run: " + ", ".join(f"{k} = {_fmt(results[task][k])}" for k in extra) + "."]
        sel = results.get("samples", {}).get(task, {}).get("selection")
        if sel:
            lines += ["", f"Best-sample rule: {sel}."]
        if task in TASK_NOTES:
            lines += ["", TASK_NOTES[task]]
        lines.append("")
    if results.get("meta"):
        lines += ["## Run", ""] + [f"- {k}: {v}" for k, v in results["meta"].items()] + [""]
    return "\n".join(lines)


def write_results_md(path: str | Path, results: Mapping[str, Any], plots: Sequence[Path] = ()) -> Path:
    """Write ``results.md`` (atomic); ``plots`` are linked at the end, relative to it."""
    text = results_markdown(results)
    if plots:
        base = Path(path).parent
        text += "\n## Plots\n\n" + "\n".join(f"![{p.stem}]({_relative(p, base)})" for p in plots) + "\n"
    return save_text(path, text)


def _relative(p: Path, base: Path) -> str:
    try:
        return Path(p).resolve().relative_to(base.resolve()).as_posix()
    except ValueError:
        return Path(p).as_posix()


# =========================================================================== plots
def _save_figure(fig: Figure, path: str | Path) -> Path:
    """Render ``fig`` to a PNG at ``path`` atomically (no pyplot state is touched)."""
    path = Path(path)
    FigureCanvasAgg(fig)
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, format="png")
    return path


def _slug(s: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", s).strip("_")


def plot_metric_bars(results: Mapping[str, Any], task: str, metric: str, path: str | Path) -> Path:
    """A bar chart of one metric across ours and the ablations, with the paper's SSOMotion
    value as a dashed line (labelled as quoted on the paper's benchmark)."""
    blocks = [("ours", results)] + list(results.get("ablations", {}).items())
    names, vals = [], []
    for name, block in blocks:
        v = block.get(task, {}).get(metric)
        if v is not None:
            names.append(name)
            vals.append(float(v))
    if not vals:
        raise ValueRangeError(f"no values of {task}.{metric} to plot")
    info = METRICS.get(metric)
    fig = Figure(figsize=(max(3.5, 1.1 * len(vals) + 2), 3.2), dpi=100)
    ax = fig.add_subplot(1, 1, 1)
    colors = ["#3b6ea8"] + ["#9aa9b8"] * (len(vals) - 1)
    bars = ax.bar(range(len(vals)), vals, color=colors)
    ax.bar_label(bars, fmt="%.3f", fontsize=8)
    ax.set_xticks(range(len(vals)), names, rotation=20 if len(vals) > 3 else 0, fontsize=8)
    ref = paper_value(task, metric)
    if ref is not None:
        ax.axhline(ref, color="#c0392b", linestyle="--", linewidth=1.2, label=f"paper {PAPER_SYSTEM}: {ref:g} ({PAPER_NOTE})")
        ax.legend(fontsize=6.5, loc="upper right")
    unit = f" ({info.unit})" if info and info.unit else ""
    arrow = "" if info is None else (" ↑" if info.higher_is_better else " ↓")
    ax.set_ylabel((info.label if info else metric) + unit, fontsize=9)
    ax.set_title(f"{TASK_TITLES[task]}: {info.label if info else metric}{arrow}", fontsize=9)
    ax.set_ylim(0, max(vals + ([ref] if ref is not None else [])) * 1.35 or 1.0)
    fig.tight_layout()
    return _save_figure(fig, path)


def plot_ablation_bars(results: Mapping[str, Any], folder: str | Path) -> list[Path]:
    """One ``bars_<task>_<metric>.png`` per reported metric of every task present."""
    out = []
    for task in TASKS:
        if task not in results:
            continue
        for metric in TASK_METRICS[task]:
            if any(b.get(task, {}).get(metric) is not None for b in [results, *results.get("ablations", {}).values()]):
                out.append(plot_metric_bars(results, task, metric, Path(folder) / f"bars_{task}_{metric}.png"))
    return out


def plot_locomotion_map(raster: WalkableRaster, episode: LocomotionEpisode, path_xy: np.ndarray | Sequence[np.ndarray] | None,
                        out: str | Path, success_dist: float = 0.2) -> Path:
    """Top-down map of one locomotion episode: the walkable floor, the pelvis path(s)
    ``(T, 2)`` (several samples allowed), the start (with its heading) and the goal with
    the success radius."""
    fig = Figure(figsize=(4.2, 4.2), dpi=100)
    ax = fig.add_subplot(1, 1, 1)
    ax.imshow(raster.mask.T, origin="lower", extent=raster.extent, cmap="Greys_r", vmin=-0.6, vmax=1.15, interpolation="nearest")
    paths = _paths(path_xy)
    for k, p in enumerate(paths):
        p = np.asarray(p, float)
        ax.plot(p[:, 0], p[:, 1], color="#1f77b4" if k == 0 else "#8fb8de", linewidth=1.6 if k == 0 else 0.9, zorder=3 - (k > 0))
    sx, sy = episode.start
    fx, fy = -math.sin(episode.heading), math.cos(episode.heading)
    ax.plot([sx], [sy], "o", color="#2ca02c", markersize=7, zorder=4)
    ax.annotate("", (sx + 0.4 * fx, sy + 0.4 * fy), (sx, sy), arrowprops=dict(arrowstyle="->", color="#2ca02c", lw=1.5), zorder=4)
    ax.plot([episode.goal[0]], [episode.goal[1]], "*", color="#d62728", markersize=12, zorder=4)
    ax.add_patch(_circle(episode.goal, success_dist))
    ax.set_title(episode.id, fontsize=8)
    ax.set_aspect("equal")
    ax.tick_params(labelsize=7)
    fig.tight_layout()
    return _save_figure(fig, out)


def _paths(path_xy: np.ndarray | Sequence[Any] | None) -> list[np.ndarray]:
    """One ``(T, 2)`` path or several (of different lengths: each sample stops when it is
    done) as a list of paths."""
    if path_xy is None:
        return []
    if isinstance(path_xy, np.ndarray):
        return [path_xy] if path_xy.ndim == 2 else list(path_xy)
    paths = list(path_xy)
    return [np.asarray(paths, float)] if paths and np.ndim(paths[0]) == 1 else paths


def _circle(centre: Sequence[float], r: float):
    from matplotlib.patches import Circle

    return Circle(tuple(centre), r, fill=False, color="#d62728", linewidth=1.0, zorder=4)


def plot_locomotion_maps(episodes: Iterable[LocomotionEpisode], paths: Mapping[str, Any], folder: str | Path,
                         scenes: Mapping[SceneSpec, Scene] | None = None,
                         walkable_for: Callable[[Scene], Callable[[np.ndarray], np.ndarray]] | None = None,
                         cell: float = 0.05) -> list[Path]:
    """One ``loco_<episode id>.png`` per episode with a path in ``paths`` (``{id: (T, 2)}`` or
    a list of ``(T, 2)`` samples, pelvis xy).

    Args:
        scenes: built scenes by spec (built here when missing).
        walkable_for: scene -> walkable predicate (or navigation ``WalkableMap``) drawn under
            the paths; pass the tight map the metric used. The default, the tight map of a
            procedural room's exact geometry (agent radius :data:`MAP_RADIUS`), needs a
            procedural room.
    """
    walkable_for = walkable_for or (lambda s: FootprintWalkable.of(s, MAP_RADIUS))
    scenes = dict(scenes or {})
    rasters: dict[SceneSpec, WalkableRaster] = {}
    out = []
    for e in episodes:
        if e.id not in paths:
            continue
        if e.scene not in rasters:
            scene = scenes.get(e.scene) or e.scene.build()
            lo, hi = (np.asarray(scene.meta["floor"], float) if "floor" in scene.meta else scene.bounds[:, :2])
            rasters[e.scene] = WalkableRaster.of(walkable_for(scene), lo, hi, cell)
        out.append(plot_locomotion_map(rasters[e.scene], e, paths[e.id], Path(folder) / f"loco_{_slug(e.id)}.png"))
    return out


# =========================================================================== everything
def write_report(folder: str | Path, results: Mapping[str, Any], locomotion_episodes: Iterable[LocomotionEpisode] = (),
                 locomotion_paths: Mapping[str, Any] | None = None, **map_kwargs: Any) -> dict[str, Any]:
    """Write ``results.json``, the bar charts and maps under ``plots/``, then ``results.md``.

    Returns ``{"json": path, "md": path, "bars": [paths], "maps": [paths]}``.
    """
    folder = Path(folder)
    validate_results(results)
    bars = plot_ablation_bars(results, folder / "plots")
    maps = plot_locomotion_maps(locomotion_episodes, locomotion_paths, folder / "plots", **map_kwargs) if locomotion_paths else []
    js = write_results_json(folder / "results.json", results)
    md = write_results_md(folder / "results.md", results, bars)
    return {"json": js, "md": md, "bars": bars, "maps": maps}
