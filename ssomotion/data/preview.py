"""Off-screen strips of motion frames (pyvista), for looking at retargeted and generated data.

A strip is one row per clip; each row shows a few frames of the clip as body meshes, side by
side, seen from the body's side (perpendicular to its first heading), over a floor, with
optional scene meshes (a seat, a bed) drawn in grey.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from ssomotion.body.motion import Motion
from ssomotion.render import offscreen


@dataclass
class StripRow:
    """One row of a strip.

    Attributes:
        motion: the clip (Z-up world).
        frames: frame indices to draw.
        title: caption of the row.
        spacing: metres between consecutive drawn frames along the view's horizontal axis
            (0 = draw each frame where it is, e.g. a walk that moves on by itself).
        props: extra ``(vertices (V, 3), faces (F, 3))`` meshes, moved with frame 0's copy.
        view: horizontal viewing direction (2,) in the world; None = from the body's left.
    """

    motion: Motion
    frames: Sequence[int]
    title: str = ""
    spacing: float = 0.0
    props: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)
    view: tuple[float, float] | None = None


def render_strip(rows: Sequence[StripRow], path: str | Path, body_model, width: int = 1800, row_height: int = 420,
                 caption: str = "") -> Path:  # fmt: skip
    """Render ``rows`` to the PNG ``path`` (atomic); returns the path."""
    import pyvista as pv

    plotter = offscreen.plotter((width, row_height * len(rows)), shape=(len(rows), 1))
    faces = np.asarray(body_model.faces)
    for r, row in enumerate(rows):
        plotter.subplot(r, 0)
        plotter.set_background("white")
        verts = row.motion.replace(params=row.motion.params[list(row.frames)], actions=()).vertices(body_model)
        joints0 = row.motion.replace(params=row.motion.params[:1], actions=()).joints(body_model)[0]
        if row.view is not None:
            side = np.array([row.view[0], row.view[1], 0.0])
        else:  # look at the body's left side: from -x of the body frame (its left)
            x = joints0[2] - joints0[1]
            side = -np.array([x[0], x[1], 0.0])
        side /= np.linalg.norm(side)
        along = np.cross([0.0, 0.0, 1.0], side)  # screen right, for a camera looking along -side
        travel = (verts[-1].mean(0) - verts[0].mean(0)) @ along
        if travel < 0:  # spread the copies the way the body moves, not against it
            along = -along
        lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
        for k, v in enumerate(verts):
            v = v + k * row.spacing * along
            plotter.add_mesh(offscreen.mesh(v, faces), color=offscreen.SKIN, smooth_shading=True, specular=0.2)
            lo, hi = np.minimum(lo, v.min(0)), np.maximum(hi, v.max(0))
        for k in range(len(verts) if row.spacing else 1):
            for pv_, pf in row.props:
                shifted = np.asarray(pv_) + k * row.spacing * along
                plotter.add_mesh(offscreen.mesh(shifted, pf), color=offscreen.PROP,
                                 smooth_shading=False, opacity=0.85)  # fmt: skip
                lo, hi = np.minimum(lo, shifted.min(0)), np.maximum(hi, shifted.max(0))
        centre = 0.5 * (lo + hi)
        size = hi - lo
        floor = pv.Plane(center=(centre[0], centre[1], 0.0), direction=(0, 0, 1), i_size=size[0] + 1.0, j_size=size[1] + 1.0)
        plotter.add_mesh(floor, color=offscreen.FLOOR, lighting=False)
        eye = centre + 10.0 * side + np.array([0.0, 0.0, 1.2])
        plotter.camera_position = [tuple(eye), tuple(centre), (0.0, 0.0, 1.0)]
        plotter.enable_parallel_projection()
        extent_h = abs(size @ np.abs(along)) + 0.4  # horizontal extent on screen
        aspect = width / row_height
        plotter.camera.parallel_scale = 0.55 * max(hi[2] - min(lo[2], 0.0) + 0.2, extent_h / aspect)
        if row.title:
            plotter.add_text(row.title, position="upper_left", font_size=11, color="black")
        if r == len(rows) - 1 and caption:
            plotter.add_text(caption, position="lower_right", font_size=9, color="dimgray")
    return offscreen.save_png(plotter, path)


# ---------------------------------------------------------------------------- the docs strips
def _frames(start: int, stop: int, count: int) -> list[int]:
    return [int(round(f)) for f in np.linspace(start, stop - 1, count)]


def retarget_rows(body_model, mocap_dir: Path) -> list[StripRow]:
    """Rows of the retargeting strip: a CMU walk, a DeepMimic walk and turn, and a DeepMimic
    get-up played backwards (lying down)."""
    from ssomotion.data.labels import locomotion_labels, runs
    from ssomotion.data.readers.bvh import read_bvh_motion
    from ssomotion.data.readers.deepmimic import deepmimic_retargeter, read_deepmimic_motions

    mocap_dir = Path(mocap_dir)
    rows = []
    cmu = read_bvh_motion(mocap_dir / "cmu" / "131_02.bvh", body_model)
    walk = max(runs(locomotion_labels(cmu.joints(body_model))), key=lambda r: r[1] - r[0])
    a = walk[0] + (walk[1] - walk[0]) // 3
    rows.append(StripRow(cmu, _frames(a, a + 45, 10), "CMU 131_02 (BVH, 120 fps; a stylised, stooped walk) -> SMPL-X body; every 5th frame at 30 fps", spacing=0.45))
    r = deepmimic_retargeter(body_model)
    dm = read_deepmimic_motions(mocap_dir / "deepmimic" / "humanoid3d_walk.txt", body_model, "walk", 3, None, r)[0]
    rows.append(StripRow(dm, _frames(0, 40, 10), "DeepMimic humanoid3d_walk -> SMPL-X body; every 4th frame", spacing=0.35))
    turn = read_deepmimic_motions(mocap_dir / "deepmimic" / "walker" / "turn_left0.txt", body_model, "walk", 3, None, r)[0]
    rows.append(StripRow(turn, _frames(0, len(turn), 9), "DeepMimic turn_left0 (3 cycles), seen from above-behind", view=(0.0, -1.0)))
    _, down = read_deepmimic_motions(mocap_dir / "deepmimic" / "humanoid3d_getup_faceup.txt", body_model, "stand_up", 1, "lie", r)
    rows.append(StripRow(down, _frames(0, len(down), 9), "DeepMimic getup_faceup played backwards: lying down ('lie')", spacing=0.75))
    return rows


def synthetic_rows(body_model, seed: int = 0) -> list[StripRow]:
    """Rows of the synthetic strip: a walk, sits on a low and a high seat, a lie on a bed,
    and a sit that first turns and steps back to the seat (:class:`~ssomotion.data.synthetic.SitApproach`)."""
    import trimesh

    from ssomotion.data import synthetic as syn
    from ssomotion.data.posing import BodyGeometry

    geom = BodyGeometry.of(body_model)
    rng = np.random.default_rng(seed)
    rows = []
    w = syn.walk(rng, geom, path=np.stack([np.zeros(60), np.linspace(0.0, 5.0, 60)], axis=1))
    rows.append(StripRow(w, _frames(15, 60, 10), "synthetic walk: foot plants by IK, heel and toe roll; every 5th frame", spacing=0.4))
    for h in (0.42, 0.62):
        m, info = syn.sit_down(rng, geom, h)
        front = syn.seat_front_for(h)
        seat = trimesh.creation.box(extents=[0.46, 0.46, h])
        seat.apply_translation([0.0, front - 0.23, h / 2])
        rows.append(StripRow(m, _frames(0, len(m), 8), f"synthetic sit, seat {h:.2f} m (pelvis ends {np.linalg.norm(m.joints(body_model)[-1, 0] - info.target) * 100:.1f} cm from the target)",
                             spacing=0.8, props=[(seat.vertices, seat.faces)]))  # fmt: skip
    h = 0.52
    m, info = syn.lie_down(rng, geom, h, head=1.0)
    bed = trimesh.creation.box(extents=[2.0, 1.4, h])
    bed.apply_translation([0.05, -0.7, h / 2])
    rows.append(StripRow(m, _frames(info.contact // 3, info.contact + 10, 6), f"synthetic lie on a {h:.2f} m bed: sit on the edge, lift the legs, turn, lie back",
                         spacing=2.3, props=[(bed.vertices, bed.faces)], view=(0.15, 1.0)))  # fmt: skip
    h = 0.45
    approach = syn.SitApproach(distance=0.9, lateral=0.1, turn=np.radians(170.0))
    m, info = syn.sit_down(np.random.default_rng([seed, 1]), geom, h, approach=approach)
    seat = trimesh.creation.box(extents=[0.46, 0.46, h])
    seat.apply_translation([0.0, syn.seat_front_for(h) - 0.23, h / 2])
    rows.append(StripRow(m, _frames(0, len(m), 10), "synthetic sit from 0.9 m away, facing the seat: turns and steps back in short steps, then sits",
                         spacing=0.8, props=[(seat.vertices, seat.faces)], view=(-1.0, 0.0)))  # fmt: skip
    return rows
