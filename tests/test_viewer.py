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

from viewer.body import CapsulePoser, preload

preload()  # torch before any OpenGL context (see viewer.body.preload); collection time is early enough

REPO = Path(__file__).resolve().parents[1]
MISSING_CHECKPOINT = REPO / "tests" / "no-such-checkpoint.pt"


def _require_display() -> None:
    if os.environ.get("DISPLAY"):
        return
    msg = "no X display (run the tests under scripts/with-display.sh, as `make test` does)"
    if os.environ.get("CI"):
        pytest.fail(msg + "; under CI the viewer tests must run")
    pytest.skip(msg)


@pytest.fixture(scope="module")
def qapp():
    _require_display()
    os.environ.setdefault("QT_QPA_PLATFORM", "xcb")
    from PySide6.QtWidgets import QApplication

    return QApplication.instance() or QApplication(["ssomotion-tests"])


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
    QTest.keyClick(window, Qt.Key.Key_N)
    settle(window)
    assert s.frame_index == 30
    QTest.keyClick(window, Qt.Key.Key_Space)
    assert s.playing
    settle(window, 0.4)
    QTest.keyClick(window, Qt.Key.Key_Space)
    assert not s.playing and s.frame_index != 30
    QTest.keyClick(window, Qt.Key.Key_R)
    settle(window)
    assert s.frame_index == 0 and not s.playing
    QTest.keyClick(window, Qt.Key.Key_D)  # disabled until synthesis: says so, changes nothing
    assert s.frame_index == 0 and "synthesis" in s.status.text
    s.apply_motion(None)
    s.set_start(-0.3, -0.25, 0.0)
    settle(window)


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
    goal = s.goal
    q = _floor_point_pixel(window, (0.3, -1.0))
    QTest.mousePress(window.plotter, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier, q)
    for dx in range(0, 60, 6):
        QTest.mouseMove(window.plotter, q + QPoint(dx, dx // 3))
    QTest.mouseRelease(window.plotter, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier, q + QPoint(60, 20))
    settle(window)
    assert s.goal == goal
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


def test_view_screenshot_command(tmp_path):
    _require_display()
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


def test_view_command_reports_a_missing_scene(tmp_path):
    r = subprocess.run([sys.executable, "-m", "ssomotion", "view", str(tmp_path / "nope.ply"), "--screenshot",
                        str(tmp_path / "x.png")], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "nope.ply" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_map_hover_reads_out_label_and_depth(window):
    from PySide6.QtCore import QPoint
    from PySide6.QtTest import QTest

    img = window.maps_panel.panels["down"].image
    QTest.mouseMove(img, QPoint(101, 101))  # map pixel (50, 50): under the pelvis
    settle(window)
    text = window.maps_panel.readout.text()
    assert "down" in text and "[50, 50]" in text and "floor" in text and "depth" in text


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
