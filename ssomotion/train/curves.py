"""Loss curves of training runs: read ``losses.csv`` (step, loss, running mean), plot them."""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

import numpy as np

from ssomotion.errors import InputFileError


def read_losses(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(steps, loss, running)`` of a run's ``losses.csv``; a resumed run's repeated steps
    keep their last value."""
    path = Path(path)
    try:
        rows = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except (OSError, ValueError) as exc:
        raise InputFileError(path, f"not a losses.csv with columns step,loss,running ({exc})") from None
    if rows.shape[1] != 3 or len(rows) == 0:
        raise InputFileError(path, f"expected rows of step,loss,running, got {rows.shape[1]} column(s) in {len(rows)} row(s)")
    steps = rows[:, 0].astype(np.int64)
    _, last = np.unique(steps[::-1], return_index=True)
    keep = np.sort(len(steps) - 1 - last)
    return steps[keep], rows[keep, 1], rows[keep, 2]


def plot_losses(curves: Mapping[str, tuple[np.ndarray, np.ndarray, np.ndarray]], out: str | Path) -> Path:
    """One panel per run (raw loss faint, running mean bold, log scale), written atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ssomotion.io import atomic_path

    fig, axes = plt.subplots(1, len(curves), figsize=(5 * len(curves), 3.4), squeeze=False)
    for ax, (name, (steps, loss, running)) in zip(axes[0], curves.items()):
        ax.plot(steps, loss, lw=0.5, alpha=0.35, label="loss")
        ax.plot(steps, running, lw=1.6, label="running mean")
        ax.set_yscale("log")
        ax.set_xlabel("step")
        ax.set_title(name)
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    out = Path(out)
    with atomic_path(out, ".png") as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return out
