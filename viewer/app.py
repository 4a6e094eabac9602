"""``ssomotion view``: open the window, or take a screenshot of it, or render off-screen.

* With a display: the Qt window; ``screenshot`` loads everything, grabs the whole window
  (3D view and panels) to a PNG and exits.
* Without a display but with Xvfb installed and a ``screenshot`` asked for: the same, on a
  private Xvfb.
* Otherwise: one line on stdout, then an off-screen render (the 3D view through the same
  renderables, beside the tri-plane contact sheet) to the screenshot path.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

import numpy as np

from ssomotion.errors import SSOMotionError
from viewer.display import PrivateXvfb, have_display

log = logging.getLogger(__name__)

DEFAULT_SIZE = (1600, 1000)


def run_view(scene: str | Path | None = None, motion: str | Path | None = None, checkpoint: str | Path | None = None,
             screenshot: str | Path | None = None, start: tuple[float, float, float] | None = None,
             size: tuple[int, int] = DEFAULT_SIZE) -> int:
    """Entry point of ``ssomotion view`` (returns the exit code; user errors raise
    :class:`SSOMotionError`)."""
    if have_display():
        return run_window(scene, motion, checkpoint, screenshot, start, size)
    if screenshot is not None and PrivateXvfb.available():
        with PrivateXvfb(size):
            return run_window(scene, motion, checkpoint, screenshot, start, size)
    out = Path(screenshot) if screenshot else Path(f"{Path(scene).stem if scene else 'demo_room'}_view.png")
    why = "DISPLAY is not set" + ("" if PrivateXvfb.available() else " and Xvfb is not installed")
    print(f"ssomotion view: no display ({why}); rendering the 3D view and the maps off-screen to {out}")
    return run_headless(scene, motion, checkpoint, out, start, size)


def _session(checkpoint):
    from viewer.session import Session

    _one_torch_thread()
    return Session(checkpoint=checkpoint)


def _one_torch_thread() -> None:
    """The viewer poses one body per frame; torch's thread pool only adds latency to such a
    tiny batch (36 ms instead of 5 ms per frame on two cores, fighting the renderer). A
    rollout backend that needs threads may raise it again."""
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        pass


def run_window(scene, motion, checkpoint, screenshot, start, size) -> int:
    from viewer.body import preload

    preload()  # torch before any GL context (see viewer.body.preload)
    if os.environ.get("DISPLAY") and not os.environ.get("QT_QPA_PLATFORM"):
        os.environ["QT_QPA_PLATFORM"] = "xcb"
    from PySide6.QtWidgets import QApplication

    from viewer.window import MainWindow

    app = QApplication.instance() or QApplication(["ssomotion view"])
    session = _session(checkpoint)
    win = MainWindow(session, size)
    win.show()
    if screenshot is None:
        def after_scene() -> None:
            if start is not None:
                session.set_start(*start)
            if motion is not None:
                win.load_motion(motion)

        win.load_scene(scene, then=after_scene)
        return int(app.exec())
    try:
        _load_blocking(win, scene, motion, start)
        path = Path(screenshot)
        img = win.grab_window()
        from viewer.window import qimage_to_array

        arr = qimage_to_array(img)
        origin = win.plotter.mapTo(win, win.plotter.rect().topLeft())
        area = arr[origin.y() : origin.y() + win.plotter.height(), origin.x() : origin.x() + win.plotter.width()]
        if area.std() < 1.0:
            raise SSOMotionError(f"screenshot {path}: the 3D view rendered as a uniform image (no OpenGL?)")
        if win.save_screenshot(path) is None:
            raise SSOMotionError(session.status.text)
        print(f"wrote {path} ({img.width()}x{img.height()}, scene {session.scene_name})")
        return 0
    finally:
        win.close()
        app.processEvents()


def _load_blocking(win, scene, motion, start) -> None:
    s = win.session
    win.load_scene(scene)
    win.wait_idle()
    if s.prepared is None:
        raise SSOMotionError(s.status.text or "could not load the scene")
    if start is not None and not s.set_start(*start):
        raise SSOMotionError(s.status.text)
    if motion is not None:
        win.load_motion(motion)
        win.wait_idle()
        if s.motion is None:
            raise SSOMotionError(s.status.text or f"could not load {motion}")
    win.wait_idle()


def run_headless(scene, motion, checkpoint, out: Path, start, size) -> int:
    """Off-screen render of the 3D view beside the contact sheet, to ``out``."""
    import tempfile

    from PIL import Image

    from ssomotion.io import atomic_path
    from ssomotion.occupancy.sheet import contact_sheet
    from viewer.body import preload
    from viewer.renderables import render_offscreen

    preload()
    s = _session(checkpoint)
    if not s.load_scene(scene):
        raise SSOMotionError(s.status.text)
    if start is not None and not s.set_start(*start):
        raise SSOMotionError(s.status.text)
    if motion is not None and not s.load_motion(motion):
        raise SSOMotionError(s.status.text)
    view = render_offscreen(s, size)
    with tempfile.TemporaryDirectory() as tmp:
        sheet_path = contact_sheet(s.maps, Path(tmp) / "sheet.png")
        sheet = Image.open(sheet_path).convert("RGB")
        sheet.load()
    h = view.shape[0]
    sheet = sheet.resize((max(1, round(sheet.width * h / sheet.height)), h), Image.Resampling.LANCZOS)
    canvas = Image.new("RGB", (view.shape[1] + sheet.width, h), "white")
    canvas.paste(Image.fromarray(np.ascontiguousarray(view)), (0, 0))
    canvas.paste(sheet, (view.shape[1], 0))
    with atomic_path(out, suffix=".png") as tmp_out:
        canvas.save(tmp_out, format="PNG")
    print(f"wrote {out} ({canvas.width}x{canvas.height}, off-screen, scene {s.scene_name})")
    return 0
