"""Contact sheet of tri-plane maps: 6 planes x (RGB, depth, semantic) with a label legend."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ssomotion.io import atomic_path
from ssomotion.occupancy.triplane import MODEL_PLANES, PLANES, TriPlaneMaps
from ssomotion.semantics.palette import colorize_labels, label_palette
from ssomotion.semantics.vocab import GLOBAL

PLANE_TITLES = {
    "neg_x": "-x (left)",
    "pos_x": "+x (right)",
    "neg_y": "-y (behind)",
    "pos_y": "+y (front)",
    "down": "down (top view)",
    "up": "up (ceiling; not fed to the model)",
}


def contact_sheet(maps: TriPlaneMaps, path: str | Path, title: str = "") -> Path:
    """Render ``maps`` to a PNG at ``path`` (atomic) and return the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    empty = maps.grid.empty_depth * maps.grid.spacing
    fig, axes = plt.subplots(len(PLANES), 3, figsize=(10, 3.0 * len(PLANES)), constrained_layout=True)
    present: set[int] = set()
    for r, name in enumerate(PLANES):
        m = maps[name]
        present |= set(np.unique(m.label).tolist())
        aspect = "equal"
        axes[r, 0].imshow(m.rgb, interpolation="nearest", aspect=aspect)
        im = axes[r, 1].imshow(m.depth, cmap="viridis_r", vmin=0, vmax=empty, interpolation="nearest", aspect=aspect)
        axes[r, 2].imshow(colorize_labels(m.label), interpolation="nearest", aspect=aspect)
        tag = "" if name in MODEL_PLANES else " *"
        axes[r, 0].set_ylabel(PLANE_TITLES[name] + tag, fontsize=9)
        fig.colorbar(im, ax=axes[r, 1], fraction=0.046, pad=0.02, label="depth (m)")
        for c in range(3):
            axes[r, c].set_xticks([])
            axes[r, c].set_yticks([])
    for c, t in enumerate(("RGB", "depth", "semantic")):
        axes[0, c].set_title(t)
    present.discard(0)
    pal = label_palette()
    handles = [Patch(color=pal[i] / 255.0, label=f"{i} {GLOBAL.names[i]}") for i in sorted(present)]
    if handles:
        fig.legend(handles=handles, loc="outside lower center", ncol=min(5, len(handles)), fontsize=8, title="labels")
    f = maps.frame
    fig.suptitle(title or f"pelvis ({f.pelvis[0]:.2f}, {f.pelvis[1]:.2f}, {f.pelvis[2]:.2f}) m, heading {f.heading_deg:.0f} deg")
    path = Path(path)
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=90, format="png")
    plt.close(fig)
    return path


def save_maps_npz(maps: TriPlaneMaps, path: str | Path) -> Path:
    """Write ``{plane}_{depth|rgb|label}`` for the six planes plus ``label_names``, ``pelvis``
    and ``heading`` (degrees) to ``path`` (atomic)."""
    from ssomotion.io import save_npz

    return save_npz(path, **maps.to_arrays(), label_names=np.array(GLOBAL.names),
                    pelvis=maps.frame.pelvis, heading=np.float64(maps.frame.heading_deg))
