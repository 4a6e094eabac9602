"""The viewer's penetration read-outs over the project's measure (ssomotion.penetration), in
the real Qt window under a display, with the real body model (the built-in mannequin or
SMPL-X) and real pyvista rendering: a standing body reads clean, a body pushed into the
floor is red with the floor and the furniture apart, each channel's worst frame is one
click away, and a scene without a floor says so instead of failing."""

from __future__ import annotations

import numpy as np
import pytest

from test_viewer import MISSING_CHECKPOINT, grab_array, qapp, settle  # noqa: F401 - qapp is a fixture

from ssomotion.penetration import NO_FLOOR_NOTE
from ssomotion.scene.rooms import DEMO_STAND_POSE

#: Free floor of the demo room (between the coffee table and the bed) and a spot in the bed.
FREE_XY, BED_XY = (0.3, 1.4), (1.6, 1.4)


@pytest.fixture(scope="module")
def window(qapp):  # noqa: F811 - the imported fixture
    from PySide6.QtTest import QTest

    from viewer.body import ModelPoser, load_body_poser
    from viewer.session import Session
    from viewer.window import MainWindow

    body = load_body_poser()
    assert isinstance(body, ModelPoser), f"the viewer fell back to the stand-in: {body.describe()}"
    win = MainWindow(Session(body=body, checkpoint=MISSING_CHECKPOINT), size=(1400, 900))
    win.show()
    QTest.qWaitForWindowExposed(win)
    assert win.load_scene(None) and win.wait_idle(180), "loading the demo room timed out"
    yield win
    win.close()
    qapp.processEvents()


def stand(body, xy, floor_z: float = 0.0) -> np.ndarray:
    """``(69,)`` the viewer's standing pose at ``xy`` facing -x, soles at ``floor_z``."""
    return body.stand_params(xy[0], xy[1], floor_z, 90.0)


def load_params(window, path, params: np.ndarray) -> None:
    """Write ``params (T, 69)`` as a 30 fps motion file and load it in ``window``."""
    np.savez(path, params=np.asarray(params, np.float32), fps=np.float64(30))
    assert window.load_motion(path) and window.wait_idle(120), window.session.status.text
    settle(window)


def red_vertices(window) -> np.ndarray:
    """``(V,) bool`` body vertices drawn red (the penetration colour) now."""
    c = window.view.body.vertex_colors.astype(int)
    return (c[:, 0] > 200) & (c[:, 1] < 160) & (c[:, 2] < 170) & (c[:, 0] - c[:, 1] > 50)


def bar_frames(panel, channel: str) -> set[int]:
    """Frames with a bar in ``channel``'s lane of the plot, read from its pixels."""
    from viewer.widgets import CHANNEL_COLORS

    img = grab_array(panel.plot).astype(int)
    y0, y1 = panel.plot.lane(channel)
    lane = img[y0:y1]
    hit = np.zeros(lane.shape[:2], bool)
    for rgb in CHANNEL_COLORS[channel]:
        hit |= (np.abs(lane - np.array(rgb)).sum(-1) < 12)
    return {panel.plot.frame_at(x) for x in np.flatnonzero(hit.any(0))}


def reddish_pixels(window) -> int:
    img = window.plotter.screenshot(return_img=True)[..., :3].astype(int)
    return int(((img[..., 0] > 150) & (img[..., 1] < 100) & (img[..., 2] < 100)).sum())


@pytest.mark.slow
def test_a_standing_body_shows_clean(window, tmp_path):
    s = window.session
    assert s.penetration_kind == "mesh distance" and s.penetration_note == ""
    assert (s.start.x, s.start.y) == pytest.approx(DEMO_STAND_POSE[:2])
    assert s.start.floor_z == pytest.approx(s.prepared.measure.floor.height, abs=1e-6)
    st = s.body_state
    assert st.depths.count("objects") == st.depths.count("floor") == 0 and not red_vertices(window).any()
    assert "furniture 0 · floor 0 vertices" in window.view.overlay.text
    # the start pose itself, and a few steps along free floor, as a motion: every frame clean
    steps = [s.current_params()] + [stand(s.body, (FREE_XY[0] + 0.1 * k, FREE_XY[1])) for k in range(5)]
    load_params(window, tmp_path / "stand.npz", np.stack(steps))
    panel = window.penetration_panel
    p = s.penetration
    assert p.penetrating_frames == 0 and p.worst == -1
    assert p.floor.max_depth <= p.tolerance and p.objects.max_depth <= p.tolerance
    assert panel.channel_labels["objects"].text() == "furniture: clean · 0/6 frames"
    assert panel.channel_labels["floor"].text() == "floor: clean · 0/6 frames"
    assert panel.current_label.text() == "now: furniture: frame 1 clean; floor: frame 1 clean"
    assert not any(b.isEnabled() for b in (panel.worst_btn, *panel.channel_btns.values()))
    assert bar_frames(panel, "objects") == bar_frames(panel, "floor") == set()
    s.apply_motion(None)
    settle(window)


def test_a_body_pushed_into_the_floor_is_red_with_the_floor_apart(window, tmp_path):
    s = window.session
    frames = [stand(s.body, FREE_XY)] * 3 + [stand(s.body, FREE_XY, -0.30)] + [stand(s.body, FREE_XY)] * 3
    load_params(window, tmp_path / "sunk.npz", np.stack(frames))
    p, panel = s.penetration, window.penetration_panel
    assert p.floor.worst == 3 and p.floor.depth[3] == pytest.approx(0.30, abs=1e-3)
    assert list(np.flatnonzero(p.floor.count)) == [3] and not p.objects.count.any()
    assert panel.channel_labels["objects"].text() == "furniture: clean · 0/7 frames"
    floor_line = panel.channel_labels["floor"].text()
    assert floor_line == f"floor: frame 4, {p.floor.count[3]} vertices 30.0 cm deep · 1/7 frames"
    assert bar_frames(panel, "floor") == {3} and bar_frames(panel, "objects") == set()
    assert panel.title.text().endswith("(mesh distance, deeper than 1 cm; full bar 30.0 cm)")
    s.seek(3)
    settle(window)
    red = red_vertices(window)
    assert red.sum() == p.floor.count[3] == s.body_state.depths.count("floor") > 100
    assert (red == s.body_state.penetrating).all()
    assert "furniture 0 · floor" in window.view.overlay.text
    assert panel.current_label.text() == f"now: furniture: frame 4 clean; floor: frame 4, {p.floor.count[3]} vertices 30.0 cm deep"
    # on screen: the sunk legs (the floor hidden with the scene) are red, until the switch takes it away
    for layer in ("scene", "skeleton", "sensor_box"):
        s.set_layer(layer, False)
    cam = window.plotter.camera
    knees = s.body_state.vertices[s.body_state.penetrating].mean(0)
    cam.focal_point, cam.position, cam.up = knees, knees + (1.6, 0.0, 0.6), (0.0, 0.0, 1.0)
    window.plotter.renderer.ResetCameraClippingRange()
    settle(window)
    on = reddish_pixels(window)
    s.set_layer("penetration", False)
    settle(window)
    off = reddish_pixels(window)
    assert on > off + 500, (on, off)
    for layer in ("scene", "skeleton", "sensor_box", "penetration"):
        s.set_layer(layer, True)
    window.reset()
    s.apply_motion(None)
    settle(window)


@pytest.mark.slow
def test_each_channel_s_worst_frame_is_one_click_away(window, tmp_path):
    from PySide6.QtCore import Qt
    from PySide6.QtTest import QTest

    s = window.session
    frames = [stand(s.body, FREE_XY)] * 16
    frames[5] = stand(s.body, BED_XY)  # in the bed
    frames[11] = stand(s.body, FREE_XY, -0.12)  # 12 cm into the floor
    frames[13] = stand(s.body, FREE_XY, -0.05)
    load_params(window, tmp_path / "both.npz", np.stack(frames))
    p, panel = s.penetration, window.penetration_panel
    assert p.objects.worst == 5 and p.floor.worst == 11 and p.objects.depth[5] > p.floor.depth[11]
    assert bar_frames(panel, "objects") == {5} and bar_frames(panel, "floor") == {11, 13}
    for name, frame, said in (("floor", 11, "worst floor: frame 12,"), ("objects", 5, "worst furniture: frame 6,")):
        s.seek(0)
        settle(window)
        QTest.mouseClick(panel.channel_btns[name], Qt.MouseButton.LeftButton)
        settle(window)
        assert s.frame_index == frame and window.status_label.text().startswith(said)
        assert red_vertices(window).sum() == p.channel(name).count[frame]
    s.seek(0)
    QTest.mouseClick(panel.worst_btn, Qt.MouseButton.LeftButton)  # the worst of either: the bed
    settle(window)
    assert s.frame_index == p.worst == 5
    s.apply_motion(None)
    settle(window)


def write_furniture_only(path) -> None:
    """A mesh of two boxes standing on nothing (a table and a cabinet, no floor): a PLY."""
    import trimesh

    table = trimesh.creation.box(extents=(1.2, 0.8, 0.05))
    table.apply_translation((0.0, 0.0, 0.72))
    cabinet = trimesh.creation.box(extents=(0.5, 0.5, 0.9))
    cabinet.apply_translation((1.5, 0.0, 0.45))
    trimesh.util.concatenate([table, cabinet]).export(path)


@pytest.mark.slow
def test_a_scene_without_a_floor_says_so(window, tmp_path):
    s = window.session
    write_furniture_only(tmp_path / "furniture.ply")
    assert window.load_scene(tmp_path / "furniture.ply") and window.wait_idle(180), s.status.text
    settle(window)
    try:
        assert s.penetration_note == NO_FLOOR_NOTE and s.prepared.measure.floor.height is None
        assert window.status_label.text().endswith(NO_FLOOR_NOTE)
        assert NO_FLOOR_NOTE in window.view.overlay.text
        x, y = s.start.x, s.start.y
        load_params(window, tmp_path / "low.npz", np.stack([stand(s.body, (x, y), -0.5)] * 4))
        panel = window.penetration_panel
        assert panel.isVisible() and panel.channel_labels["floor"].text() == f"floor: {NO_FLOOR_NOTE}"
        assert not panel.channel_btns["floor"].isEnabled() and NO_FLOOR_NOTE in window.status_label.text()
        assert "floor" not in panel.current_label.text()
        assert not s.seek_worst_penetration("floor") and s.status.text == NO_FLOOR_NOTE
    finally:
        s.apply_motion(None)
        assert window.load_scene(None) and window.wait_idle(180)
