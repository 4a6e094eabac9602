"""The off-screen pieces every headless picture draws with (real pyvista, real files)."""

from __future__ import annotations

import imageio.v2 as imageio
import numpy as np
import pytest

from ssomotion.render import offscreen
from ssomotion.scene.rooms import demo_room
from ssomotion.semantics.groups import WALL_CLASSES, label_mask


def _skin(img: np.ndarray) -> np.ndarray:
    """Pixels of the body's colour under any shading: warm (red well above blue), not grey."""
    rgb = img[..., :3].astype(int)
    return (rgb[..., 0] - rgb[..., 2] > 40) & (rgb[..., 0] > 60)


def test_a_scene_splits_into_shown_and_wall_faces():
    scene = demo_room()
    shown, hidden = offscreen.scene_faces(scene, WALL_CLASSES)
    assert len(shown) + len(hidden) == len(scene.faces) and len(hidden) > 0 and len(shown) > 0
    labels = scene.face_label_array()
    walls = label_mask(WALL_CLASSES)[labels]
    assert {tuple(f) for f in hidden} == {tuple(f) for f in np.asarray(scene.faces)[walls]}


def test_a_body_mesh_draws_in_skin_and_the_png_is_written_whole(tmp_path):
    pl = offscreen.plotter((200, 160))
    box = offscreen.mesh(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float), np.array([[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]]))
    pl.add_mesh(box, color=offscreen.SKIN)
    pl.set_background("white")
    path = offscreen.save_png(pl, tmp_path / "tet.png")
    img = imageio.imread(path)
    assert img.shape[:2] == (160, 200) and _skin(img).mean() > 0.02
    assert [p.name for p in tmp_path.iterdir()] == ["tet.png"]  # no temporary left behind


@pytest.mark.slow
def test_the_synthetic_strip_shows_a_body_in_every_row(tmp_path):
    """``ssomotion data preview synthetic``: five rows (walk, two sits, a lie, a sit that
    turns and steps back), each with the body drawn."""
    from ssomotion.cli import main

    out = tmp_path / "strip.png"
    assert main(["data", "preview", "synthetic", "--out", str(out)]) == 0
    img = imageio.imread(out)
    assert img.shape[0] == 5 * 420
    for r in range(5):
        assert _skin(img[r * 420 : (r + 1) * 420]).mean() > 0.01, f"row {r} shows no body"


@pytest.mark.slow
def test_the_contact_sheet_script_draws_a_motion(tmp_path):
    """``scripts/render_frames.py`` (the dev tool the notes' renders come from) on a short
    standing motion in the demo room: both sheets are written and show the body."""
    import subprocess
    import sys
    from pathlib import Path

    from ssomotion.body.model import default_body_model
    from ssomotion.body.motion import Motion
    from ssomotion.body.motion_file import write_motion_file
    from ssomotion.scene.rooms import DEMO_STAND_POSE
    from ssomotion.synthesis.targets import standing_params

    x, y, heading = DEMO_STAND_POSE
    stand = standing_params(default_body_model(), (x, y), heading, 0.0)
    motion = write_motion_file(tmp_path / "stand.npz", Motion(np.repeat(stand[None], 6, axis=0), actions=("walk",) * 6))
    script = Path(__file__).resolve().parents[1] / "scripts" / "render_frames.py"
    done = subprocess.run([sys.executable, str(script), str(motion), "-o", str(tmp_path / "sheet"), "--frames", "2"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    for view in ("side", "behind"):
        img = imageio.imread(tmp_path / f"sheet_{view}.png")
        assert img.shape[0] == 420 and _skin(img).mean() > 0.01, view


def test_the_cutaway_mesh_hides_the_walls_on_the_camera_side():
    """The one cut-away scene drawing (the viewer's scene layer and the videos): seen from +x
    the +x wall's faces are hidden and the -x wall's kept; `hidden` hides every wall face,
    `solid` none; the same view again changes nothing; off, no actor shows."""
    from ssomotion.render.scene_mesh import CutawayMesh

    scene = demo_room()
    walls = label_mask(WALL_CLASSES)[scene.face_label_array()]
    pl = offscreen.plotter((160, 120))
    try:
        m = CutawayMesh(pl, scene.vertices, scene.faces, scene.colors, walls)
        assert set(m.actors) == {"room", "walls"} and m.walls.n_cells == walls.sum()
        lo, hi = np.asarray(scene.vertices).min(0), np.asarray(scene.vertices).max(0)
        centre = (lo + hi) / 2
        camera, focal = centre + [8.0, 0.0, 3.0], centre
        assert m.cut_for_view(camera, focal, "cutaway") and not m.cut_for_view(camera, focal, "cutaway")
        x = m.wall_centers[:, 0]
        assert m.hidden[x > hi[0] - 0.2].all() and not m.hidden[x < lo[0] + 0.2].any()
        assert m.walls.n_cells == (~m.hidden).sum()
        assert m.cut_for_view(camera, focal, "hidden") and m.hidden.all() and m.walls.n_cells == 0
        assert m.cut_for_view(camera, focal, "solid") and not m.hidden.any()
        m.show(False)
        assert not any(a.GetVisibility() for a in m.actors.values())
    finally:
        pl.close()
