"""The viewer at 1280 x 800 (issue 16, item 3) under a display: the laptop layout and its
memory, "Synthesize to the end", the start pose following a loaded motion, the follow
camera, A/B comparison (also ``ssomotion view --second``), "Record video…" and "Export
motion…". A real window, real clicks and keys (QTest), file dialogs answered by typing into
them, and screenshots checked."""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pytest

from qt_helpers import qapp, require_display  # noqa: F401  (qapp is a fixture)

from viewer.body import CapsulePoser, preload

preload()  # torch before any OpenGL context

SIZE = (1280, 800)


def open_window(session, layout=None):
    from PySide6.QtTest import QTest

    from viewer.window import MainWindow

    win = MainWindow(session, size=SIZE, layout=layout)
    win.show()
    QTest.qWaitForWindowExposed(win)
    win.activateWindow()
    QTest.qWaitForWindowActive(win)
    return win


@pytest.fixture(scope="module")
def laptop(qapp, tiny_ckpt, tmp_path_factory):
    """A 1280 x 800 window on the demo room with a tiny random checkpoint (4 denoising steps)."""
    from viewer.layout import LayoutStore
    from viewer.session import Session

    s = Session(body=CapsulePoser("viewer tests"), checkpoint=tiny_ckpt)
    s.rollout_backend.steps = 4
    win = open_window(s, LayoutStore(tmp_path_factory.mktemp("config") / "layout.json"))
    assert win.load_scene(None) and win.wait_idle(120), s.status.text
    yield win
    win.close()
    qapp.processEvents()


def focus(win) -> None:
    """Make ``win`` the active window again (its keys are window shortcuts)."""
    from PySide6.QtTest import QTest

    win.raise_()
    win.activateWindow()
    assert QTest.qWaitForWindowActive(win)


def settle(win, seconds: float = 0.05) -> None:
    from PySide6.QtWidgets import QApplication

    end = time.monotonic() + seconds
    while time.monotonic() < end:
        QApplication.processEvents()
        time.sleep(0.005)
    assert win.wait_idle(240)


def wait_until(cond, timeout: float = 60.0) -> bool:
    from PySide6.QtWidgets import QApplication

    end = time.monotonic() + timeout
    while time.monotonic() < end:
        QApplication.processEvents()
        if cond():
            return True
        time.sleep(0.005)
    return False


def walk(body, start, end, heading, n=40):
    """``(n, 69)`` params of a body gliding from ``start`` to ``end`` (x, y) facing ``heading``."""
    xs, ys = np.linspace(start[0], end[0], n), np.linspace(start[1], end[1], n)
    return np.stack([body.stand_params(x, y, 0.0, heading) for x, y in zip(xs, ys)]).astype(np.float32)


def save_motion(path, body, params, fps=30.0):
    np.savez(path, params=params, joints=body.joints(params), fps=np.float64(fps))
    return path


def answer_file_dialog(win, path, name_filter: str | None = None) -> None:
    """Type ``path`` into the window's next file dialog and press Enter (as a user would)."""
    from PySide6.QtCore import Qt, QTimer
    from PySide6.QtTest import QTest
    from PySide6.QtWidgets import QDialogButtonBox, QLineEdit

    deadline = time.monotonic() + 20

    def fill() -> None:
        dlg = getattr(win, "file_dialog", None)
        if dlg is None or not dlg.isVisible():
            if time.monotonic() < deadline:
                QTimer.singleShot(30, fill)
            return
        if name_filter is not None:
            dlg.selectNameFilter(name_filter)
        edit = dlg.findChild(QLineEdit, "fileNameEdit")
        edit.setText(str(path))  # typed at once: no completer popup to swallow the click
        buttons = dlg.findChild(QDialogButtonBox)
        ok = buttons.button(QDialogButtonBox.StandardButton.Open) or buttons.button(QDialogButtonBox.StandardButton.Save)
        QTest.mouseClick(ok, Qt.MouseButton.LeftButton)
        QTimer.singleShot(2000, lambda: dlg.reject() if dlg.isVisible() else None)  # never hang the test

    QTimer.singleShot(30, fill)


def window_shot(win) -> np.ndarray:
    from viewer.window import qimage_to_array

    return qimage_to_array(win.grab_window())


def view_area(win, img) -> np.ndarray:
    from PySide6.QtCore import QPoint

    o = win.plotter.mapTo(win, QPoint(0, 0))
    return img[o.y() : o.y() + win.plotter.height(), o.x() : o.x() + win.plotter.width()]


def projected_box(win, lo, hi) -> np.ndarray:
    """``(8, 2)`` VTK display pixels of the corners of the box ``[lo, hi]``."""
    corners = np.array([[(hi if i & b else lo)[k] for k, b in enumerate((1, 2, 4))] for i in range(8)])
    return np.array([win.view.world_to_display(c) for c in corners])


def box_pixels(win, lo, hi, shape) -> tuple[slice, slice]:
    """Rows and columns of a screenshot ``(H, W)`` of the 3D view covered by the box ``[lo, hi]``."""
    xy = projected_box(win, lo, hi)
    h, w = shape[:2]
    x0, x1 = int(max(0, xy[:, 0].min())), int(min(w, xy[:, 0].max() + 1))
    y0, y1 = int(max(0, h - 1 - xy[:, 1].max())), int(min(h, h - xy[:, 1].min()))
    return slice(y0, y1), slice(x0, x1)


def render(win) -> np.ndarray:
    win.flush()
    return np.asarray(win.plotter.screenshot(return_img=True, transparent_background=False))[..., :3].astype(int)


# =========================================================================== layout
@pytest.mark.slow
def test_laptop_layout_gives_the_3d_view_55_percent(laptop):
    from PySide6.QtCore import QPoint

    win = laptop
    assert (win.width(), win.height()) == SIZE
    assert win.tabbed_layout  # the two side docks share one tabbed column
    share = win.plotter.width() / win.width()
    assert share >= 0.55, share
    o = win.plotter.mapTo(win, QPoint(0, 0))
    assert o.x() == 0  # the view starts at the window's left edge
    # the screenshot shows it: its left 55 % are the 3D view's own pixels
    img = window_shot(win)
    vtk = render(win)
    cols = int(0.55 * win.width())
    shown = img[o.y() : o.y() + win.plotter.height(), :cols].astype(int)
    close = np.abs(shown - vtk[:, :cols]).max(-1) <= 40
    assert close.mean() > 0.9, close.mean()
    # ... and the dock's tabs are the controls and the maps, the controls raised
    assert not win.controls_dock.visibleRegion().isEmpty() and win.maps_dock.visibleRegion().isEmpty()


@pytest.mark.slow
def test_docks_collapse_and_the_layout_is_remembered(laptop, tmp_path, monkeypatch):
    from PySide6.QtCore import Qt
    from PySide6.QtTest import QTest
    from PySide6.QtWidgets import QAbstractButton

    from viewer.layout import ENV_LAYOUT, LayoutStore, default_layout_path

    monkeypatch.setenv(ENV_LAYOUT, str(tmp_path / "moved.json"))
    assert default_layout_path() == tmp_path / "moved.json" and LayoutStore.default().path == tmp_path / "moved.json"
    store = LayoutStore(tmp_path / "layout.json")
    win = open_window(laptop.session.__class__(body=laptop.session.body, checkpoint=tmp_path / "none.pt"), store)
    try:
        assert not win.layout_restored  # nothing saved yet: the default layout
        win.session.apply_scene(laptop.session.prepared)
        settle(win)
        wide = win.plotter.width()
        close_btn = win.controls_dock.findChild(QAbstractButton, "qt_dockwidget_closebutton")
        QTest.mouseClick(close_btn, Qt.MouseButton.LeftButton)  # collapse the tabbed column's controls
        settle(win)
        assert not win.controls_dock.isVisible() and win.maps_dock.isVisible()
        close_btn = win.maps_dock.findChild(QAbstractButton, "qt_dockwidget_closebutton")
        QTest.mouseClick(close_btn, Qt.MouseButton.LeftButton)
        settle(win)
        assert not win.maps_dock.isVisible() and win.plotter.width() > wide + 300  # the view takes the room
    finally:
        win.close()
    assert store.path.is_file()
    win = open_window(laptop.session.__class__(body=laptop.session.body, checkpoint=tmp_path / "none.pt"), store)
    try:
        win.session.apply_scene(laptop.session.prepared)
        settle(win)
        assert win.layout_restored
        assert not win.controls_dock.isVisible() and not win.maps_dock.isVisible()
        assert win.plotter.width() / win.width() > 0.95
        win.default_layout_action.trigger()  # View > Default layout brings both back
        settle(win)
        assert win.controls_dock.isVisible() and win.plotter.width() / win.width() >= 0.55
    finally:
        win.close()


# =========================================================================== start pose
def test_start_pose_panel_follows_the_loaded_motion(laptop, tmp_path):
    s = laptop.session
    c = laptop.controls
    params = walk(s.body, (2.0, -0.2), (0.3, -0.2), 30.0, n=12)
    save_motion(tmp_path / "m.npz", s.body, params)
    assert laptop.load_motion(tmp_path / "m.npz") and laptop.wait_idle(60)
    settle(laptop)
    first = s.body.joints(params[:1])[0, 0]
    assert (s.start.x, s.start.y) == pytest.approx((float(first[0]), float(first[1])), abs=1e-4)
    assert s.start.heading_deg == pytest.approx(30.0, abs=0.5)
    assert (c.sx.value(), c.sy.value(), c.sh.value()) == pytest.approx((first[0], first[1], 30.0), abs=0.01)
    assert s.showing == "motion" and s.frame_index == 0  # still showing the motion, at its first frame
    s.apply_motion(None)
    s.set_start(-0.3, -0.25, 0.0)
    settle(laptop)


# =========================================================================== synthesis to the end
@pytest.mark.slow
def test_shift_n_synthesizes_to_the_end_and_cancel_keeps_the_state(laptop):
    from PySide6.QtCore import Qt
    from PySide6.QtTest import QTest

    win, s = laptop, laptop.session
    focus(win)
    s.set_start(-0.3, -0.25, 0.0)
    assert s.set_goal((0.4, 1.2))
    settle(win)
    assert win.controls.to_end_btn.isEnabled()
    seen = []  # every progress text the timeline is given (events arrive in batches between polls)
    set_busy = win.timeline.set_busy
    win.timeline.set_busy = lambda text, fraction=0.0: (seen.append(text), set_busy(text, fraction))
    try:
        QTest.keyClick(win, Qt.Key.Key_N, Qt.KeyboardModifier.ShiftModifier)
        assert wait_until(lambda: not win.busy and not win._to_end, 300)
        settle(win)
    finally:
        win.timeline.set_busy = set_busy
    assert s.rollout is not None and s.rollout.finished, s.status.text
    assert any(t and t.startswith("to the end: round 2, step 4/4") for t in seen), seen  # progress named the rounds
    assert s.num_frames >= 80 and "synthesis finished" in s.status.text
    full = s.num_frames
    # the button starts a new one; Cancel stops it in its first round, the state is kept and N goes on
    QTest.mouseClick(win.controls.to_end_btn, Qt.MouseButton.LeftButton)
    assert win.busy and win.timeline.cancel_btn.isEnabled()
    QTest.mouseClick(win.timeline.cancel_btn, Qt.MouseButton.LeftButton)
    settle(win)
    assert s.rollout is not None and not s.rollout.finished
    assert "cancelled" in s.status.text and s.num_frames < full
    frames = s.num_frames
    QTest.keyClick(win, Qt.Key.Key_N)  # step-wise meaning kept
    settle(win)
    assert s.num_frames > frames
    s.cancel_rollout()
    s.apply_motion(None)
    s.clear_goal()
    settle(win)


# =========================================================================== follow camera
@pytest.mark.slow
def test_follow_camera_keeps_the_body_in_view_and_out_of_walls(laptop, tmp_path):
    from PySide6.QtCore import Qt
    from PySide6.QtTest import QTest

    from ssomotion.render.camera import clear_distance

    win, s = laptop, laptop.session
    focus(win)
    # along the south wall (its inner face near y = -2.5), seen from the south: the kept view is behind the wall
    params = walk(s.body, (-2.2, -2.15), (0.5, -2.15), -90.0, n=30)
    save_motion(tmp_path / "wall.npz", s.body, params)
    assert win.load_motion(tmp_path / "wall.npz") and win.wait_idle(60)
    win.reset()
    settle(win)
    QTest.keyClick(win, Qt.Key.Key_F)
    settle(win)
    assert win.follow is not None and win.follow_action.isChecked()
    occ = s.occupancy
    w, h = win.plotter.window_size
    blocked = 0
    QTest.keyClick(win, Qt.Key.Key_Space)  # play
    frames = set()
    assert wait_until(lambda: frames.add(s.frame_index) or len(frames) >= 12 or not s.playing, 30)
    QTest.keyClick(win, Qt.Key.Key_Space)
    for i in (0, 7, 15, 22, 29):
        s.seek(i)
        settle(win)
        verts = s.body_state.vertices
        lo, hi = verts.min(0), verts.max(0)
        centre = (lo + hi) / 2
        need = win.follow.needed_distance(float(np.linalg.norm(hi - lo)) / 2, win.plotter.camera.view_angle, w / h)
        blocked += clear_distance(occ, centre, win.follow.direction, need, skip=0.5) < need - 1e-6
        cam = np.asarray(win.plotter.camera.position)
        assert occ.lookup(occ.voxel_of(cam[None]))[0] < 0, f"frame {i}: the camera is inside a voxel"
        seg = centre[None] + np.linspace(0.5, 1.0, 200)[:, None] * (cam - centre)[None]
        assert not (occ.lookup(occ.voxel_of(seg)) >= 0).any(), f"frame {i}: a wall between the camera and the body"
        xy = projected_box(win, lo, hi)
        assert (xy >= 0).all() and (xy[:, 0] < w).all() and (xy[:, 1] < h).all(), f"frame {i}: body box leaves the view"
        if i in (0, 29):  # and the screenshot shows the body inside that box
            on = render(win)
            s.set_layer("body", False)
            s.set_layer("skeleton", False)
            off = render(win)
            s.set_layer("body", True)
            s.set_layer("skeleton", True)
            rows, cols = box_pixels(win, lo, hi, on.shape)
            assert (np.abs(on - off).max(-1) > 30)[rows, cols].sum() > 500
    assert blocked >= 3, "the kept direction should be blocked by the wall for most frames (the test's point)"
    QTest.keyClick(win, Qt.Key.Key_F)
    assert win.follow is None
    s.apply_motion(None)
    win.reset()
    settle(win)


# =========================================================================== A/B comparison
def bed_motion(body, n=31, grazing=8, worst=20):
    xs = np.full(n, 0.3)
    xs[grazing], xs[worst] = 1.1, 1.6
    return np.stack([body.stand_params(x, 1.4, 0.0, -90.0) for x in xs]).astype(np.float32)


@pytest.mark.slow
def test_second_motion_is_a_synced_ghost_with_its_penetration_plot(laptop, tmp_path):
    from PySide6.QtCore import QPoint, Qt
    from PySide6.QtTest import QTest

    from viewer.compare import GHOST_RGB

    win, s = laptop, laptop.session
    focus(win)
    a = walk(s.body, (-0.3, -0.9), (0.5, -0.9), -90.0, n=31)
    save_motion(tmp_path / "a.npz", s.body, a)
    save_motion(tmp_path / "b.npz", s.body, bed_motion(s.body))
    assert win.load_motion(tmp_path / "a.npz") and win.wait_idle(60)
    answer_file_dialog(win, tmp_path / "b.npz")
    QTest.mouseClick(win.controls.second_btn, Qt.MouseButton.LeftButton)
    settle(win, 0.2)
    cmp = win.compare
    assert cmp.motion is not None and cmp.label == "b.npz", s.status.text
    assert "b.npz" in win.controls.second_label.text() and win.controls.clear_second_btn.isEnabled()
    # B's penetration comes from the same measure: the bed frames 8 and 20, beside A's clean plot
    assert list(np.flatnonzero(cmp.profile.objects.count)) == [8, 20] and s.penetration.objects.count.sum() == 0
    panel = win.penetration_panel
    assert panel.second_box.isVisible()
    a_box = panel.plot.geometry()
    b_box = panel.second_box.geometry()
    assert b_box.left() >= a_box.right() and abs(b_box.center().y() - a_box.center().y()) < a_box.height()
    from viewer.window import qimage_to_array

    plot = qimage_to_array(panel.second_plot.grab().toImage())
    y0, y1 = panel.second_plot.lane("objects")
    cols = np.flatnonzero(((plot[y0:y1, :, 0] > 100) & (plot[y0:y1, :, 1] < 60)).any(0))
    assert {panel.second_plot.frame_at(x) for x in cols} == {8, 20}
    assert "B" in panel.second_title.text() and "2/31 frames" in panel.second_title.text()
    # frame-synced: the timeline drives both; B's ghost follows the frame
    focus(win)  # the file dialog was the active window; the keys are window shortcuts
    QTest.keyClick(win, Qt.Key.Key_Right)
    settle(win)
    assert cmp.frame_index() == s.frame_index == 1
    s.seek(20)
    settle(win)
    ghost = win.ghost.vertices
    assert ghost is not None
    np.testing.assert_allclose(ghost, s.body.pose(cmp.motion.params[20][None])[0][0], atol=1e-5)
    assert panel.second_plot.current == 20
    QTest.keyClick(win, Qt.Key.Key_Space)
    assert wait_until(lambda: s.frame_index != 20, 10)
    QTest.keyClick(win, Qt.Key.Key_Space)
    settle(win)
    assert cmp.frame_index() == s.frame_index and np.allclose(
        win.ghost.vertices, s.body.pose(cmp.motion.params[s.frame_index][None])[0][0], atol=1e-5)
    # the screenshot shows the ghost: bluish pixels in its box that go when B is cleared
    s.seek(10)  # B stands beside the bed here (in frame 20 it is inside it)
    win.plotter.camera.focal_point = (0.3, 1.4, 0.8)
    win.plotter.camera.position = (-2.4, 1.0, 2.6)
    win.plotter.renderer.ResetCameraClippingRange()
    settle(win)
    with_ghost = view_area(win, window_shot(win)).astype(int)
    gv = win.ghost.vertices
    rows, cols = box_pixels(win, gv.min(0), gv.max(0), with_ghost.shape)
    QTest.mouseClick(win.controls.clear_second_btn, Qt.MouseButton.LeftButton)
    settle(win)
    assert cmp.motion is None and win.ghost.vertices is None and not panel.second_box.isVisible()
    without = view_area(win, window_shot(win)).astype(int)
    diff = np.abs(with_ghost - without).max(-1) > 20
    assert diff[rows, cols].sum() > 400, diff[rows, cols].sum()
    tint = (with_ghost - without)[rows, cols][diff[rows, cols]]
    blue = np.asarray(GHOST_RGB)
    assert (tint @ (blue - blue.mean())).mean() > 0  # shifted toward the ghost's blue
    s.apply_motion(None)
    win.reset()
    settle(win)


@pytest.mark.slow
def test_synthesize_again_with_another_seed_fills_the_second_slot(laptop):
    from PySide6.QtCore import Qt
    from PySide6.QtTest import QTest

    win, s = laptop, laptop.session
    focus(win)
    s.set_start(-0.3, -0.25, 0.0)
    assert s.set_goal((0.4, 1.2))
    settle(win)
    QTest.mouseClick(win.controls.synth_btn, Qt.MouseButton.LeftButton)  # A: the first round, seed 0
    settle(win)
    first = s.motion
    assert first is not None and s.num_frames == 30
    QTest.mouseClick(win.controls.again_btn, Qt.MouseButton.LeftButton)
    settle(win)
    cmp = win.compare
    assert cmp.motion is not None and cmp.label == "seed 1" and cmp.next_seed == 2, s.status.text
    assert s.motion is first  # A untouched
    assert len(cmp.motion) >= 30 and cmp.profile is not None and len(cmp.profile) == len(cmp.motion)
    assert not np.allclose(cmp.motion.params[10], first.params[10])  # another seed, another motion
    assert win.ghost.vertices is not None and win.penetration_panel.second_box.isVisible()
    cmp.clear()
    s.cancel_rollout()
    s.apply_motion(None)
    s.clear_goal()
    settle(win)


# =========================================================================== video and export
@pytest.mark.slow
def test_record_video_writes_every_frame_and_cancel_writes_nothing(laptop, tmp_path):
    import imageio.v2 as imageio
    from PySide6.QtCore import Qt
    from PySide6.QtTest import QTest

    win, s = laptop, laptop.session
    focus(win)
    save_motion(tmp_path / "w.npz", s.body, walk(s.body, (-0.3, -0.9), (0.8, -0.9), -90.0, n=12))
    assert win.load_motion(tmp_path / "w.npz") and win.wait_idle(60)
    s.seek(3)
    settle(win)
    out = tmp_path / "clip.mp4"
    answer_file_dialog(win, out)
    win.record_action.trigger()
    seen = set()
    assert wait_until(lambda: seen.add(win.timeline.progress.format()) or (win.recorder is None and out.exists()), 120)
    settle(win)
    assert "recorded 12 frames" in s.status.text and s.frame_index == 3  # the frame shown is back
    assert any(t.startswith("recording frame") for t in seen)
    reader = imageio.get_reader(str(out))
    try:
        frames = np.stack(list(reader.iter_data()))  # (len(reader) is inf: no list(reader))
    finally:
        reader.close()
    w, h = win.plotter.window_size
    assert frames.shape == (12, h // 8 * 8, w // 8 * 8, 3)
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).max(-1).mean() > 0.5  # the body moved
    assert frames.std() > 10
    # cancelled: nothing written, the state kept
    out2 = tmp_path / "cancelled.mp4"
    assert win.record_video(out2) and win.busy and win.timeline.cancel_btn.isEnabled()
    assert wait_until(lambda: win.recorder is None or win.recorder.written >= 2, 60)
    QTest.mouseClick(win.timeline.cancel_btn, Qt.MouseButton.LeftButton)
    settle(win)
    assert win.recorder is None and not out2.exists() and not list(tmp_path.glob(".cancelled*"))
    assert "cancelled" in s.status.text
    s.apply_motion(None)
    settle(win)


def test_export_motion_action_writes_both_formats_and_reports_errors(laptop, tmp_path):
    win, s = laptop, laptop.session
    focus(win)
    params = walk(s.body, (-0.3, -0.9), (0.8, -0.9), -90.0, n=10)
    save_motion(tmp_path / "w.npz", s.body, params)
    assert win.load_motion(tmp_path / "w.npz") and win.wait_idle(60)
    out = tmp_path / "walk.npz"
    answer_file_dialog(win, out, "AMASS SMPL-X (*.npz)")
    win.export_action.trigger()
    settle(win, 0.2)
    assert out.is_file(), s.status.text
    with np.load(out) as z:
        assert z["poses"].shape == (10, 165) and z["trans"].shape == (10, 3)
        assert float(z["mocap_frame_rate"]) == 30.0
    assert "exported 10 frames" in s.status.text
    bvh = tmp_path / "walk.bvh"
    answer_file_dialog(win, bvh, "BVH, Y up for Blender (*.bvh)")
    win.export_action.trigger()
    settle(win, 0.2)
    text = bvh.read_text()
    assert text.startswith("HIERARCHY") and "Frames: 10" in text and "y up" in s.status.text
    # errors go to the status bar, nothing is written
    bad = tmp_path / "walk.txt"
    answer_file_dialog(win, bad)
    win.export_action.trigger()
    settle(win, 0.2)
    assert s.status.is_error and "unknown output format" in win.status_label.text() and not bad.exists()
    assert not win.export_motion(tmp_path / "y.npz", up="y") and "Z up" in s.status.text
    s.apply_motion(None)
    settle(win)


# --------------------------------------------------------------------------- ssomotion view --second
REPO = Path(__file__).resolve().parents[1]


def view_main(*args, timeout: float = 300):
    """``ssomotion view ARGS`` through :func:`ssomotion.cli.main`, in a fresh interpreter (its
    own QApplication and window, as from the shell) on this test's display."""
    import subprocess
    import sys

    code = "import sys; from ssomotion.cli import main; raise SystemExit(main(['view'] + sys.argv[1:]))"
    env = dict(os.environ, QT_QPA_PLATFORM="xcb")
    return subprocess.run([sys.executable, "-c", code, *map(str, args)], cwd=REPO, env=env, capture_output=True,
                          text=True, timeout=timeout)


def save_params(path, params, fps=30.0):
    """A motion file with ``params`` only: the viewer computes the joints with its own body."""
    np.savez(path, params=params, fps=np.float64(fps))
    return path


@pytest.mark.slow
def test_view_command_draws_the_second_motion_as_the_ghost(tmp_path):
    """``ssomotion view --motion A --second B --screenshot``: the window at 1280 x 800 (B's long
    penetration read-out does not widen it) with B as the translucent blue ghost; the same
    command without ``--second`` differs in the 3D view only there."""
    require_display()
    from PIL import Image

    from viewer.compare import GHOST_RGB

    body = CapsulePoser("viewer tests")
    a = save_params(tmp_path / "a.npz", walk(body, (-0.3, -0.9), (0.5, -0.9), -90.0, n=31))
    b = bed_motion(body)  # frame 11 beside the bed; two frames in it
    b[3:6, 68] -= 0.1  # and three under the floor: a long read-out for B, both channels
    b = save_params(tmp_path / "second_motion_of_the_comparison.npz", b)
    shots = {}
    for name, extra in (("ab", ["--second", b]), ("a", [])):
        out = tmp_path / f"{name}.png"
        r = view_main("--motion", a, *extra, "--frame", 11, "--screenshot", out, "--size", "1280x800")
        assert r.returncode == 0, r.stderr[-2000:]
        assert f"wrote {out} (1280x800" in r.stdout
        img = np.asarray(Image.open(out).convert("RGB")).astype(int)
        assert img.shape == (800, 1280, 3)
        shots[name] = img
    # inside the 3D view (the left 55 % at least, under the menu bar, above the timeline)
    area = (slice(40, 520), slice(0, 700))
    diff = np.abs(shots["ab"] - shots["a"]).max(-1)[area] > 20
    assert 300 < diff.sum() < 0.05 * diff.size, diff.sum()  # the ghost, not another layout or camera
    tint = (shots["ab"] - shots["a"])[area][diff]
    blue = np.asarray(GHOST_RGB)
    assert (tint @ (blue - blue.mean())).mean() > 0  # shifted toward the ghost's blue


def test_view_command_rejects_a_bad_second_motion_in_one_line(tmp_path, capsys):
    """A missing or non-motion ``--second`` (and a bad ``--frame``): one line naming it, exit
    code 2, no screenshot; before any window opens."""
    from ssomotion.cli import main

    a = save_params(tmp_path / "a.npz", walk(CapsulePoser("viewer tests"), (-0.3, -0.9), (0.5, -0.9), -90.0, n=31))
    bad = tmp_path / "bad.npz"
    np.savez(bad, poses=np.zeros((3, 165)))
    shot = tmp_path / "shot.png"
    cases = [
        (["--second", tmp_path / "nope.npz"], ["nope.npz", "no such motion file"]),
        (["--second", bad], ["bad.npz", "not a motion file"]),
        (["--second", a, "--frame", 32], ["--frame 32", "31 frames"]),
        (["--frame", 0], ["--frame"]),
    ]
    for extra, expect in cases:
        argv = ["view", "--motion", str(a), *map(str, extra), "--screenshot", str(shot), "--size", "1280x800"]
        assert main(argv) == 2, extra
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("ssomotion view: error:") and all(e in err[0] for e in expect), err
        assert not shot.exists()
    assert main(["view", "--frame", "3", "--screenshot", str(shot)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "needs --motion" in err[0] and not shot.exists()


#: Run ``ssomotion view ARGS`` (no --screenshot: the interactive window) through cli.main, and
#: quit it once slot B is filled, printing what the window shows.
INTERACTIVE = """
import sys, time
from PySide6.QtCore import QTimer
from PySide6.QtWidgets import QApplication
app = QApplication(['ssomotion view'])
t0 = time.monotonic()

def check():
    from viewer.window import MainWindow
    wins = [w for w in app.topLevelWidgets() if isinstance(w, MainWindow)]
    w = wins[0] if wins else None
    if w is None or w.busy or w.compare.motion is None:
        if time.monotonic() - t0 > 120:
            print('timed out:', w and w.session.status.text, flush=True)
            app.exit(3)
        else:
            QTimer.singleShot(200, check)
        return
    print('shown', w.session.frame_index, w.compare.label, w.width(), not w.maps_dock.visibleRegion().isEmpty(), flush=True)
    app.quit()

QTimer.singleShot(500, check)
from ssomotion.cli import main
raise SystemExit(main(['view'] + sys.argv[1:]))
"""


@pytest.mark.slow
def test_view_command_opens_the_window_with_the_second_motion(tmp_path):
    """``ssomotion view --motion A --second B --frame N --tab maps`` without ``--screenshot``:
    the window loads A, then B from A's result (A's worker thread may still be returning
    then; freeing it under it aborted the process: "QThread: Destroyed while thread is still
    running"), on frame N with the maps in front."""
    import subprocess
    import sys

    require_display()
    body = CapsulePoser("viewer tests")
    a = save_params(tmp_path / "a.npz", walk(body, (-0.3, -0.9), (0.5, -0.9), -90.0, n=130))
    b = save_params(tmp_path / "b.npz", bed_motion(body, n=130))  # as long as a synthesised sit (B's job outlasts A's thread)
    env = dict(os.environ, QT_QPA_PLATFORM="xcb", XDG_CONFIG_HOME=str(tmp_path / "config"))
    r = subprocess.run([sys.executable, "-c", INTERACTIVE, "--motion", str(a), "--second", str(b), "--frame", "7",
                        "--tab", "maps", "--size", "1280x800"], cwd=REPO, env=env, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, (r.stdout + r.stderr)[-2000:]
    assert "shown 6 b.npz 1280 True" in r.stdout, r.stdout
