"""The Qt viewer under a display (``make test`` runs pytest under scripts/with-display.sh,
which starts a private Xvfb): the window, its panels, keys, clicks on the 3D view and
``ssomotion view --screenshot``. Skipped without any display, but they must run under CI."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from qt_helpers import qapp, require_display  # noqa: F401  (qapp is a fixture)

from viewer.body import CapsulePoser, preload

preload()  # torch before any OpenGL context (see viewer.body.preload); collection time is early enough

REPO = Path(__file__).resolve().parents[1]
MISSING_CHECKPOINT = REPO / "tests" / "no-such-checkpoint.pt"


@pytest.fixture(scope="module")
def window(qapp):
    from PySide6.QtTest import QTest

    from viewer.session import Session
    from viewer.window import MainWindow

    # no checkpoint: the synthesis buttons must be disabled (checked below)
    win = MainWindow(Session(body=CapsulePoser("viewer tests"), checkpoint=MISSING_CHECKPOINT), size=(1400, 900))
    win.show()
    QTest.qWaitForWindowExposed(win)
    win.activateWindow()
    assert win.load_scene(None)
    assert win.wait_idle(120), "loading the demo room timed out"
    yield win
    win.close()
    qapp.processEvents()


def settle(win, seconds: float = 0.05) -> None:
    from PySide6.QtWidgets import QApplication

    end = time.monotonic() + seconds
    while time.monotonic() < end:
        QApplication.processEvents()
        time.sleep(0.005)
    win.wait_idle(30)


def write_walk(path, body, n=40):
    xs = np.linspace(-0.3, 0.5, n)
    params = np.stack([body.stand_params(x, -0.25, 0.0, -90.0) for x in xs])
    np.savez(path, params=params, joints=body.joints(params), fps=np.float64(30))


@pytest.mark.slow
def test_window_opens_with_panels(window):
    from PySide6.QtWidgets import QDockWidget

    s = window.session
    assert s.scene_name == "demo_room" and "loaded demo_room" in window.status_label.text()
    docks = {d.windowTitle() for d in window.findChildren(QDockWidget)}
    assert {"Scene and task", "Timeline"} <= docks and any("Tri-plane" in d for d in docks)
    panels = window.maps_panel.panels
    assert list(panels) == ["neg_x", "pos_x", "neg_y", "pos_y", "down", "up"]
    for plane, panel in panels.items():
        pm = panel.image.pixmap()
        assert pm is not None and not pm.isNull()
        assert (pm.width(), pm.height()) == ((202, 202) if plane in ("down", "up") else (202, 162))
    assert "not fed to the model" in panels["up"].title.text()
    # no checkpoint: the buttons are disabled and say why
    c = window.controls
    assert not c.synth_btn.isEnabled() and c.synth_btn.toolTip().startswith("needs a checkpoint (synthesis module)")
    assert not c.denoise_btn.isEnabled()
    # the 3D view is not blank
    shot = window.plotter.screenshot(return_img=True)
    assert shot.std() > 10


def test_map_panels_follow_the_start_pose(window):
    from PySide6.QtCore import Qt
    from PySide6.QtTest import QTest

    s = window.session
    before = window.maps_panel.panels["down"].image.pixmap().toImage()
    n = s.maps_computed
    QTest.keyClick(window, Qt.Key.Key_Left, Qt.KeyboardModifier.ShiftModifier)  # turn the start 5 deg
    settle(window)
    assert s.start.heading_deg == pytest.approx(5.0)
    assert s.maps_computed == n + 1
    assert window.maps_panel.panels["down"].image.pixmap().toImage() != before
    window.controls.sx.setValue(0.1)  # the spin box drives the session
    settle(window)
    assert s.start.x == pytest.approx(0.1) and s.maps.frame.pelvis[0] == pytest.approx(0.1)
    window.maps_panel.panels["pos_y"].mode.setCurrentIndex(2)
    settle(window)
    assert s.map_modes["pos_y"] == "semantic" and window.maps_panel.label_key.isVisible()
    s.set_start(-0.3, -0.25, 0.0)
    settle(window)


@pytest.mark.slow
def test_keys_step_and_play(window, tmp_path):
    from PySide6.QtCore import Qt
    from PySide6.QtTest import QTest

    s = window.session
    write_walk(tmp_path / "walk.npz", s.body)
    assert window.load_motion(tmp_path / "walk.npz")
    assert window.wait_idle(30) and s.num_frames == 40
    QTest.keyClick(window, Qt.Key.Key_Right)
    QTest.keyClick(window, Qt.Key.Key_Right)
    settle(window)
    assert s.frame_index == 2 and window.timeline.slider.value() == 2
    QTest.keyClick(window.plotter, Qt.Key.Key_Left)  # with the 3D view focused, too
    settle(window)
    assert s.frame_index == 1
    QTest.keyClick(window, Qt.Key.Key_N)  # no round_frames / history in the file: rounds every 30 - 5 frames
    settle(window)
    assert s.frame_index == 25
    QTest.keyClick(window, Qt.Key.Key_Space)
    assert s.playing
    settle(window, 0.4)
    QTest.keyClick(window, Qt.Key.Key_Space)
    assert not s.playing and s.frame_index != 25
    QTest.keyClick(window, Qt.Key.Key_R)
    settle(window)
    assert s.frame_index == 0 and not s.playing
    QTest.keyClick(window, Qt.Key.Key_D)  # disabled until synthesis: says so, changes nothing
    assert s.frame_index == 0 and "synthesis" in s.status.text
    s.apply_motion(None)
    s.set_start(-0.3, -0.25, 0.0)
    settle(window)


def grab_array(widget) -> np.ndarray:
    """What ``widget`` paints, ``(H, W, 3) uint8``."""
    from viewer.window import qimage_to_array

    return qimage_to_array(widget.grab().toImage())


def expected_panel(maps, plane, mode) -> np.ndarray:
    """The library's map image of ``plane`` at the panels' screen scale."""
    from viewer.maps import max_depth, plane_image
    from viewer.widgets import MAP_SCALE

    img = plane_image(maps[plane], mode, max_depth(maps))
    return np.repeat(np.repeat(img, MAP_SCALE, 0), MAP_SCALE, 1)


def bed_motion(body, n=31, grazing=8, worst=20):
    """Standing beside the bed (x 1.2 .. 2.9 m) except frame ``grazing`` (at its edge) and
    ``worst`` (standing in it): a motion with a known penetration."""
    xs = np.full(n, 0.3)
    xs[grazing], xs[worst] = 1.1, 1.6
    return np.stack([body.stand_params(x, 1.4, 0.0, -90.0) for x in xs]).astype(np.float32)


def _floor_point_pixel(window, xy):
    p = window.widget_point((xy[0], xy[1], 0.0))
    assert 0 <= p.x() < window.plotter.width() and 0 <= p.y() < window.plotter.height()
    return p


def test_click_on_floor_sets_goal_and_drag_does_not(window):
    from PySide6.QtCore import QPoint, Qt
    from PySide6.QtTest import QTest

    s = window.session
    s.clear_goal()
    window.reset()
    settle(window)
    target = (0.2, 1.3)  # free floor between the coffee table and the bed
    p = _floor_point_pixel(window, target)
    QTest.mouseClick(window.plotter, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier, p)
    settle(window)
    assert s.goal is not None, s.status.text
    assert np.hypot(s.goal[0] - target[0], s.goal[1] - target[1]) < 0.05
    assert window.controls.goal_label.text().startswith("(0.2")
    # a drag (camera rotation) sets no goal
    # the goal lies under the pointer (its screen position is the click's) and its pin is drawn
    gx, gy = window.view.world_to_display(s.goal)
    px, py = window.display_point(p.x(), p.y())
    assert np.hypot(gx - px, gy - py) < 3
    assert "goal" in window.view.markers.actors
    # a drag (camera rotation) sets no goal, even where a click would
    goal = s.goal
    cam = window.plotter.camera.position
    q = _floor_point_pixel(window, (0.3, -1.0))
    QTest.mousePress(window.plotter, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier, q)
    for dx in range(0, 60, 6):
        QTest.mouseMove(window.plotter, q + QPoint(dx, dx // 3), 5)
    QTest.mouseRelease(window.plotter, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier, q + QPoint(60, 20))
    settle(window)
    assert s.goal == goal
    assert window.plotter.camera.position != pytest.approx(cam)  # it was a real drag: the view turned
    window.reset()
    settle(window)


def test_shift_click_sets_start_and_furniture_click_offers_tasks(window):
    from PySide6.QtCore import Qt
    from PySide6.QtTest import QTest

    s = window.session
    window.reset()
    settle(window)
    p = _floor_point_pixel(window, (0.3, -0.8))
    QTest.mouseClick(window.plotter, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.ShiftModifier, p)
    settle(window)
    assert np.hypot(s.start.x - 0.3, s.start.y + 0.8) < 0.05, s.status.text
    # shift-drag turns the start toward the pointer (here: east, heading -90), the camera stays
    cam = window.plotter.camera.position
    east = _floor_point_pixel(window, (1.0, -0.8))
    QTest.mousePress(window.plotter, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.ShiftModifier, p)
    for k in range(1, 11):
        QTest.mouseMove(window.plotter, p + (east - p) * (k / 10))
    QTest.mouseRelease(window.plotter, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.ShiftModifier, east)
    settle(window)
    assert s.start.heading_deg == pytest.approx(-90.0, abs=4.0)
    assert np.hypot(s.start.x - 0.3, s.start.y + 0.8) < 0.05
    assert window.plotter.camera.position == pytest.approx(cam)
    bed = s.object_of(6)
    (x0, y0, _), (x1, y1, z1) = bed.bbox
    p = window.widget_point(((x0 + x1) / 2, (y0 + y1) / 2 - 0.2, 0.55))
    QTest.mouseClick(window.plotter, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier, p)
    settle(window)
    menu = window.task_menu
    actions = {a.text(): a for a in menu.actions() if a.text()}
    assert "lie on bed #6" in actions and actions["lie on bed #6"].isEnabled()
    actions["lie on bed #6"].trigger()
    menu.close()
    settle(window)
    assert s.task is not None and s.task.action == "lie" and s.task.instance == 6
    assert "lie on bed #6" in window.controls.task_label.text()
    s.clear_goal()
    s.set_start(-0.3, -0.25, 0.0)
    settle(window)


def test_error_goes_to_the_status_bar_and_state_is_kept(window, tmp_path):
    bad = tmp_path / "bad.ply"
    bad.write_text("this is not a ply file")
    assert window.load_scene(bad)
    assert window.wait_idle(30)
    s = window.session
    assert s.scene_name == "demo_room" and s.status.is_error
    assert "bad.ply" in window.status_label.text() and "bold" in window.status_label.styleSheet()


def test_window_grab_includes_the_3d_view(window, tmp_path):
    from viewer.window import qimage_to_array

    img = qimage_to_array(window.grab_window())
    o = window.plotter.mapTo(window, window.plotter.rect().topLeft())
    area = img[o.y() : o.y() + window.plotter.height(), o.x() : o.x() + window.plotter.width()]
    assert area.std() > 10
    out = window.save_screenshot(tmp_path / "win.png")
    assert out is not None and out.stat().st_size > 10_000


@pytest.mark.slow
def test_view_screenshot_command(tmp_path):
    require_display()
    out = tmp_path / "out.png"
    env = dict(os.environ, QT_QPA_PLATFORM="xcb")
    r = subprocess.run([sys.executable, "-m", "ssomotion", "view", "--screenshot", str(out), "--size", "1280x800"],
                       cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    from PIL import Image

    img = np.asarray(Image.open(out).convert("RGB"))
    assert img.shape == (800, 1280, 3)
    h, w, _ = img.shape
    middle = img[h // 5 : 4 * h // 5, int(w * 0.3) : int(w * 0.6)]  # inside the 3D view
    assert middle.std() > 10 and len(np.unique(middle.reshape(-1, 3), axis=0)) > 50
    assert_rendered(middle)


def assert_rendered(area: np.ndarray) -> None:
    """A rendered scene, not read-back garbage: most pixels equal their right neighbour
    (floor, walls, background), which random noise never does."""
    same = np.abs(area[:, 1:].astype(int) - area[:, :-1].astype(int)).max(-1) <= 3
    assert same.mean() > 0.6, f"only {same.mean():.0%} of neighbouring pixels agree: the 3D view is noise"


@pytest.mark.slow
def test_view_screenshot_on_a_private_xvfb(tmp_path):
    """No DISPLAY but Xvfb installed: the real window on a private Xvfb, and a clean exit
    (Qt and VTK let go of the X server before it stops)."""
    import shutil

    if shutil.which("Xvfb") is None:
        pytest.skip("Xvfb is not installed")
    out = tmp_path / "xvfb.png"
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "QT_QPA_PLATFORM")}
    r = subprocess.run([sys.executable, "-m", "ssomotion", "view", "--screenshot", str(out), "--size", "1024x700"],
                       cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "X11 connection broke" not in r.stderr and "off-screen" not in r.stdout
    from PIL import Image

    img = np.asarray(Image.open(out).convert("RGB"))
    assert img.shape == (700, 1024, 3) and img.std() > 10


def test_view_command_reports_a_missing_scene(tmp_path):
    r = subprocess.run([sys.executable, "-m", "ssomotion", "view", str(tmp_path / "nope.ply"), "--screenshot",
                        str(tmp_path / "x.png")], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "nope.ply" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_map_hover_reads_out_label_and_depth(window):
    from PySide6.QtCore import QPoint
    from PySide6.QtTest import QTest

    window.maps_dock.raise_()  # its tab, when the side docks share a tabbed column (narrow windows)
    settle(window)
    img = window.maps_panel.panels["down"].image
    window.maps_panel.parentWidget().parentWidget().ensureWidgetVisible(img)
    settle(window)
    QTest.mouseMove(img, QPoint(101, 101))  # map pixel (50, 50): under the pelvis
    settle(window)
    text = window.maps_panel.readout.text()
    window.controls_dock.raise_()
    assert "down" in text and "[50, 50]" in text and "floor" in text and "depth" in text


@pytest.mark.slow
def test_loading_runs_in_a_worker_and_can_be_cancelled(window, tmp_path):
    from ssomotion.scene.loaders import save_scene
    from ssomotion.scene.rooms import cluttered_room

    ply = save_scene(cluttered_room(5), tmp_path / "room5.ply")
    s = window.session
    assert window.load_scene(ply)
    assert window.busy and window.timeline.cancel_btn.isEnabled()  # returned at once: the GUI thread is free
    window.cancel_job()
    assert window.wait_idle(60)
    assert s.scene_name == "demo_room" and "cancelled" in s.status.text
    assert not window.timeline.cancel_btn.isEnabled()
    assert window.load_scene(ply) and window.wait_idle(120)  # and without cancelling it loads
    assert s.scene_name == "cluttered_5" and s.mesh is not None
    assert window.load_scene(None) and window.wait_idle(120)
    assert s.scene_name == "demo_room"


@pytest.mark.slow
def test_view_renders_off_screen_without_a_display(tmp_path):
    """No DISPLAY and no Xvfb: one line, then the off-screen render (3D view + contact sheet)."""
    out = tmp_path / "headless.png"
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "QT_QPA_PLATFORM")}
    code = ("import viewer.display as d; d.PrivateXvfb.available = staticmethod(lambda: False); "
            "from ssomotion.cli import main; raise SystemExit(main(['view', '--screenshot', %r, '--size', '800x600']))" % str(out))
    r = subprocess.run([sys.executable, "-c", code], cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    first = r.stdout.strip().splitlines()[0]
    assert first.startswith("ssomotion view: no display") and "off-screen" in first
    from PIL import Image

    img = np.asarray(Image.open(out).convert("RGB"))
    assert img.shape[0] == 600 and img.shape[1] > 800  # the 3D view, then the sheet beside it
    assert img[:, :800].std() > 10 and img[:, 800:].std() > 10


def test_p_saves_a_screenshot(window, tmp_path, monkeypatch):
    from PySide6.QtCore import Qt
    from PySide6.QtTest import QTest

    monkeypatch.chdir(tmp_path)
    QTest.keyClick(window, Qt.Key.Key_P)
    settle(window)
    shots = list(tmp_path.glob("ssomotion-view-*.png"))
    assert len(shots) == 1 and "screenshot saved" in window.session.status.text


def test_moving_the_body_shows_the_library_maps_in_the_panels(window):
    """The six panels show exactly the maps ``triplane_fast`` computes for the body's pose,
    before and after the body moves (keys and spin box), in every mode."""
    from PySide6.QtCore import Qt
    from PySide6.QtTest import QTest

    from ssomotion.occupancy.frame import BodyFrame
    from ssomotion.occupancy.triplane import PLANES, triplane_fast

    s = window.session
    s.set_start(-0.3, -0.25, 0.0)
    settle(window)
    body = s.body

    def library_maps():
        st = s.start
        return triplane_fast(s.occupancy, BodyFrame.from_heading_deg((st.x, st.y, st.floor_z + body.pelvis_height),
                                                                      st.heading_deg))

    def check(maps):
        for plane in PLANES:
            shown = grab_array(window.maps_panel.panels[plane].image)
            np.testing.assert_array_equal(shown, expected_panel(maps, plane, s.map_modes[plane]), err_msg=plane)

    before = {p: grab_array(window.maps_panel.panels[p].image) for p in PLANES}
    check(library_maps())
    QTest.keyClick(window, Qt.Key.Key_Left, Qt.KeyboardModifier.ShiftModifier)  # turn 5 degrees
    window.controls.sx.setValue(0.35)  # and walk 65 cm east
    settle(window)
    assert (s.start.x, s.start.heading_deg) == pytest.approx((0.35, 5.0))
    check(library_maps())
    changed = [p for p in PLANES if not np.array_equal(grab_array(window.maps_panel.panels[p].image), before[p])]
    assert len(changed) >= 5, changed
    s.set_map_mode("neg_x", "depth")
    s.set_map_mode("down", "semantic")
    settle(window)
    check(library_maps())
    s.set_map_mode("all", "rgb")
    s.set_start(-0.3, -0.25, 0.0)
    settle(window)


def test_n_key_uses_the_round_length_of_the_motion_file(window, tmp_path):
    from PySide6.QtCore import Qt
    from PySide6.QtTest import QTest

    s = window.session
    xs = np.linspace(-0.3, 0.5, 60)
    params = np.stack([s.body.stand_params(x, -0.25, 0.0, -90.0) for x in xs])
    np.savez(tmp_path / "rounds.npz", params=params, fps=np.float64(30), round_frames=np.int64(20), history=np.int64(4))
    assert window.load_motion(tmp_path / "rounds.npz") and window.wait_idle(60)
    assert (s.motion.round_frames, s.motion.history) == (20, 4)
    stops = []
    for _ in range(4):
        QTest.keyClick(window, Qt.Key.Key_N)
        settle(window)
        stops.append(s.frame_index)
    assert stops == [16, 32, 48, 0]  # rounds start every 20 - 4 frames; N wraps (loop on)
    assert window.timeline.slider.value() == 0
    s.apply_motion(None)
    settle(window)


def test_known_penetration_shows_red_vertices_and_the_worst_frame(window, tmp_path):
    from PySide6.QtCore import Qt
    from PySide6.QtTest import QTest

    from viewer.renderables import PENETRATION_RGB

    s = window.session
    s.set_start(-0.3, -0.25, 0.0)
    np.savez(tmp_path / "bed.npz", params=bed_motion(s.body), fps=np.float64(30))
    assert window.load_motion(tmp_path / "bed.npz") and window.wait_idle(60)
    settle(window)
    panel = window.penetration_panel
    assert window.penetration_dock.isVisible() and panel.isVisible()
    p = s.penetration
    assert p.worst == 20 and list(np.flatnonzero(p.objects.count)) == [8, 20] and not p.floor.count.any()
    furniture = panel.channel_labels["objects"].text()
    assert furniture.startswith(f"furniture: frame 21, {p.objects.count[20]} vertices") and "2/31 frames" in furniture
    assert panel.channel_labels["floor"].text() == "floor: clean · 0/31 frames"
    assert panel.worst_btn.isEnabled() and panel.channel_btns["objects"].isEnabled()
    assert not panel.channel_btns["floor"].isEnabled()
    # the plot: furniture bars at the two penetrating frames only, none in the floor lane
    plot = grab_array(panel.plot)
    y0, y1 = panel.plot.lane("objects")
    bar_cols = np.flatnonzero(((plot[y0:y1, :, 0] > 100) & (plot[y0:y1, :, 1] < 60)).any(0))
    assert {panel.plot.frame_at(x) for x in bar_cols} == {8, 20}
    f0, f1 = panel.plot.lane("floor")
    assert not ((plot[f0:f1, :, 2] > 150) & (plot[f0:f1, :, 0] < 100)).any()
    # frame 0: no red vertex; "Worst frame": frame 20, red vertices, listed as "now"
    colors0 = window.view.body.vertex_colors
    assert not (colors0 == PENETRATION_RGB).all(1).any()
    QTest.mouseClick(panel.worst_btn, Qt.MouseButton.LeftButton)
    settle(window)
    assert s.frame_index == 20 and "now: furniture: frame 21," in panel.current_label.text()
    colors = window.view.body.vertex_colors
    red = (colors[:, 0] > 200) & (colors[:, 1] < 140) & (colors[:, 2] < 140)
    assert red.sum() == p.objects.count[20] == s.body_state.penetrating.sum()
    assert (red == s.body_state.penetrating).all()
    # and the 3D view shows them: close up on the soles (inside the bed, so with the scene
    # and the skeleton switched off), red pixels that the penetration switch takes away again
    for layer in ("scene", "skeleton", "sensor_box"):
        s.set_layer(layer, False)
    cam = window.plotter.camera
    feet = s.body_state.vertices[s.body_state.penetrating].mean(0)
    cam.focal_point, cam.position, cam.up = feet, feet + (0.0, -1.2, 0.9), (0.0, 0.0, 1.0)
    window.plotter.renderer.ResetCameraClippingRange()
    settle(window)

    def reddish():
        img = window.plotter.screenshot(return_img=True)[..., :3].astype(int)
        return int(((img[..., 0] > 150) & (img[..., 1] < 100) & (img[..., 2] < 100)).sum())

    on = reddish()
    s.set_layer("penetration", False)
    settle(window)
    off = reddish()
    assert on > off + 200, (on, off)
    assert not window.penetration_dock.isVisible()
    for layer in ("scene", "skeleton", "sensor_box", "penetration"):
        s.set_layer(layer, True)
    window.reset()
    s.apply_motion(None)
    settle(window)
    assert not window.penetration_dock.isVisible()


@pytest.mark.slow
def test_screenshot_has_the_3d_view_and_six_non_blank_panels(window, tmp_path):
    from PIL import Image
    from PySide6.QtCore import QPoint

    from ssomotion.occupancy.triplane import PLANES

    s = window.session
    s.set_start(-2.2, -1.6, 30.0)  # by the shelf: the ceiling view sees the walls' tops
    settle(window)
    out = window.save_screenshot(tmp_path / "shot.png")
    assert out is not None
    img = np.asarray(Image.open(out).convert("RGB"))
    assert img.shape[:2] == (window.height(), window.width())
    o = window.plotter.mapTo(window, QPoint(0, 0))
    view = img[o.y() : o.y() + window.plotter.height(), o.x() : o.x() + window.plotter.width()]
    assert view.std() > 10 and len(np.unique(view.reshape(-1, 3), axis=0)) > 100
    assert_rendered(view)
    maps = s.maps
    window.maps_dock.raise_()  # its tab, when the side docks share a tabbed column (narrow windows)
    settle(window)
    for plane in PLANES:
        w = window.maps_panel.panels[plane].image
        window.maps_panel.parentWidget().parentWidget().ensureWidgetVisible(w)  # the dock's scroll area
    settle(window)
    out = window.save_screenshot(tmp_path / "shot2.png")
    img = np.asarray(Image.open(out).convert("RGB"))
    for plane in PLANES:
        w = window.maps_panel.panels[plane].image
        q = w.mapTo(window, QPoint(0, 0))
        area = img[q.y() : q.y() + w.height(), q.x() : q.x() + w.width()]
        assert area.shape == (w.height(), w.width(), 3), plane
        assert area.std() > 5 and len(np.unique(area.reshape(-1, 3), axis=0)) >= 3, plane
        np.testing.assert_array_equal(area, expected_panel(maps, plane, "rgb"), err_msg=plane)
    window.controls_dock.raise_()
    s.set_start(-0.3, -0.25, 0.0)
    settle(window)


def test_corrupt_motion_keeps_the_loaded_motion(window, tmp_path):
    s = window.session
    write_walk(tmp_path / "walk.npz", s.body, n=12)
    assert window.load_motion(tmp_path / "walk.npz") and window.wait_idle(60)
    motion, prepared = s.motion, s.prepared
    (tmp_path / "broken.npz").write_bytes(b"PK\x03\x04 this is not a zip archive" * 10)
    assert window.load_motion(tmp_path / "broken.npz") and window.wait_idle(60)
    assert s.status.is_error and "broken.npz" in window.status_label.text()
    assert s.motion is motion and s.prepared is prepared and s.num_frames == 12
    assert window.timeline.slider.maximum() == 11
    s.apply_motion(None)
    settle(window)


@pytest.mark.slow
def test_big_scenes_play_from_the_coarser_preview(qapp, monkeypatch):
    """While a motion plays, a scene above the playback budget is drawn from its coarser
    copy; on pause the full display mesh is back (an off-screen view of the same code)."""
    import pyvista as pv

    import viewer.session as vs
    from ssomotion.scene.rooms import cluttered_room
    from viewer.renderables import SceneView

    monkeypatch.setattr(vs, "PLAYBACK_FACES", 1_000)  # make the cluttered room "big"
    from ssomotion.scene.loaders import save_scene

    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        prepared = vs.prepare_scene(save_scene(cluttered_room(4), Path(tmp) / "room.ply"))
    assert prepared.playback_mesh is not None and len(prepared.playback_mesh.faces) < len(prepared.mesh.faces)
    s = vs.Session(body=CapsulePoser("tests"), checkpoint=MISSING_CHECKPOINT)
    s.apply_scene(prepared)
    params = np.stack([s.body.stand_params(prepared.start.x, prepared.start.y, 0.0, 0.0)] * 5)
    s.apply_motion(vs.MotionTrack(params, s.body.joints(params)))
    plotter = pv.Plotter(off_screen=True, window_size=[320, 240])
    try:
        view = SceneView(plotter, s)
        view.sync()
        mesh = view.scene_mesh

        def drawn_faces():
            return sum(a.mapper.dataset.n_cells for a in mesh.actors.values() if a.GetVisibility())

        assert mesh.drawn == "full"
        full = drawn_faces()
        s.play()
        view.sync({vs.Change.PLAYBACK})
        assert mesh.drawn == "playback" and drawn_faces() < 0.6 * full
        s.pause()
        view.sync({vs.Change.PLAYBACK})
        assert mesh.drawn == "full" and drawn_faces() == full
    finally:
        plotter.close()


@pytest.mark.slow
def test_synthesize_steps_rounds_and_denoising_in_the_window(qapp, tiny_ckpt):
    """A tiny random checkpoint: Synthesize makes a motion and the timeline grows with it; D
    steps the denoising, each step moving the ghost skeletons (the predicted x0)."""
    from PySide6.QtCore import Qt
    from PySide6.QtTest import QTest
    from viewer.session import Session
    from viewer.window import MainWindow

    ckpt = tiny_ckpt
    s = Session(body=CapsulePoser("viewer tests"), checkpoint=ckpt)
    assert s.rollout_backend is not None
    s.rollout_backend.steps = 4  # four denoising steps per round keep it quick
    win = MainWindow(s, size=(1280, 800))
    try:
        win.show()
        QTest.qWaitForWindowExposed(win)
        win.activateWindow()
        QTest.qWaitForWindowActive(win)
        assert win.load_scene(None) and win.wait_idle(120)
        assert s.set_goal((0.4, 1.2))
        settle(win)
        assert win.controls.synth_btn.isEnabled() and not win.controls.denoise_btn.isEnabled()
        QTest.mouseClick(win.controls.synth_btn, Qt.MouseButton.LeftButton)  # start + the first round
        assert win.wait_idle(180), "the first round timed out"
        settle(win)
        assert s.motion is not None and s.num_frames == 30, s.status.text
        assert win.timeline.slider.maximum() == 29 and "30" in win.timeline.frame_label.text()
        assert s.planned_path is not None and win.controls.denoise_btn.isEnabled()
        ghosts = []
        for _ in range(2):
            QTest.keyClick(win, Qt.Key.Key_D)
            assert win.wait_idle(120)
            settle(win)
            assert s.rollout.preview_x0 is not None, s.status.text
            ghosts.append(win.view.preview.ghost_points)
        assert ghosts[0] is not None and ghosts[1] is not None and ghosts[0].shape == ghosts[1].shape
        assert np.abs(ghosts[1] - ghosts[0]).max() > 1e-4  # the ghost body moved with the step
        assert "denoising step 2/4" in s.status.text
        QTest.keyClick(win, Qt.Key.Key_N)  # finish the round: the motion and the timeline grow
        assert win.wait_idle(180)
        settle(win)
        assert s.num_frames == 55 and win.timeline.slider.maximum() == 54
        assert win.view.preview.ghost_points is None  # no preview between rounds
    finally:
        win.close()
        qapp.processEvents()


@pytest.mark.slow
def test_the_viewer_and_the_video_cut_the_same_walls(qapp):
    """One cut-away drawing: for the same camera the viewer's scene layer and the motion
    video's view hide the same wall faces of the demo room (both draw through
    ssomotion.render.scene_mesh.CutawayMesh)."""
    import pyvista as pv

    import viewer.session as vs
    from ssomotion.render.camera import apply_camera
    from ssomotion.render.scene_mesh import CutawayMesh
    from ssomotion.synthesis.video import MotionView
    from viewer.renderables import SceneView

    prepared = vs.prepare_scene(None)
    s = vs.Session(body=CapsulePoser("tests"), checkpoint=MISSING_CHECKPOINT)
    s.apply_scene(prepared)
    lo, hi = prepared.scene.bounds
    centre = (np.asarray(lo) + np.asarray(hi)) / 2
    position, focal = centre + [6.0, -4.0, 3.0], centre
    plotter = pv.Plotter(off_screen=True, window_size=[320, 240])
    try:
        view = SceneView(plotter, s)
        view.sync()  # the first sync places the viewer's own camera
        apply_camera(plotter, position, focal)
        view.sync()
        part = view.scene_mesh._parts["full"]
        assert part.center == pytest.approx(centre, abs=1e-6)
        assert isinstance(part, CutawayMesh) and part.hidden.any() and not part.hidden.all()
        viewer_cut = {tuple(np.round(c, 4)) for c in part.wall_centers[part.hidden]}
    finally:
        plotter.close()

    class Ctx:
        scene, occ = prepared.scene, prepared.occupancy

    verts = np.zeros((1, 3, 3), np.float32) + np.float32(centre)
    video = MotionView(Ctx, verts, np.array([[0, 1, 2]]), size=(160, 120))
    try:
        assert video.scene_mesh.cut_for_view(position, focal, "cutaway")
        m = video.scene_mesh
        assert {tuple(np.round(c, 4)) for c in m.wall_centers[m.hidden]} == viewer_cut
    finally:
        video.close()
