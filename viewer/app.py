"""``ssomotion view``: open the window, or take a screenshot of it, or render off-screen.

* With a display: the Qt window; with ``screenshot`` it loads everything, grabs the whole
  window (3D view and panels) to a PNG and exits.
* Without a display but with Xvfb installed and a ``screenshot`` asked for: the same, on a
  private Xvfb.
* Otherwise: one line on stdout, then an off-screen render (the 3D view through the same
  renderables, beside the tri-plane contact sheet) to the screenshot path.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ssomotion.errors import SSOMotionError
from viewer.display import PrivateXvfb, have_display

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ViewOptions:
    """What ``ssomotion view`` opens and sets up before handing over (or screenshotting).

    Attributes:
        scene: scene or SSO file; None = the demo room.
        motion: motion ``.npz`` to play.
        second: a second motion ``.npz`` shown as the A/B ghost (slot B, :mod:`viewer.compare`).
        frame: the motion frame to show, 1-based as the timeline counts (None: the first).
        tab: the side dock in front when the controls and the maps are tabbed (``"controls"`` or
            ``"maps"``; None: as the layout has it, the controls in the default one).
        checkpoint: synthesis checkpoint.
        screenshot: save the window to this PNG and exit.
        start: ``(x, y, heading_deg)``; goal: ``(x, y)``; task: ``(action, instance)``;
        instruction: text; maps: one mode for all panels or six, in plane order.
        size: window size in pixels.
    """

    scene: Path | None = None
    motion: Path | None = None
    second: Path | None = None
    frame: int | None = None
    tab: str | None = None
    checkpoint: Path | None = None
    screenshot: Path | None = None
    start: tuple[float, float, float] | None = None
    goal: tuple[float, float] | None = None
    task: tuple[str, int] | None = None
    instruction: str | None = None
    maps: tuple[str, ...] = ()
    size: tuple[int, int] = (1600, 1000)


def run_view(opts: ViewOptions) -> int:
    """Entry point of ``ssomotion view`` (returns the exit code; user errors raise
    :class:`SSOMotionError`). Without a scene, a motion's own ``scene`` entry is opened
    when that file exists, else the demo room. ``second`` (the A/B ghost) is shown in the
    scene of the first motion."""
    if opts.scene is None and opts.motion is not None:
        opts = replace(opts, scene=scene_of_motion(opts.motion))
    check_motions(opts)
    if have_display():
        return run_window(opts)
    if opts.screenshot is not None and PrivateXvfb.available():
        with PrivateXvfb(opts.size):
            return run_window(opts)
    out = Path(opts.screenshot) if opts.screenshot else Path(f"{Path(opts.scene).stem if opts.scene else 'demo_room'}_view.png")
    why = "DISPLAY is not set" + ("" if PrivateXvfb.available() else " and Xvfb is not installed")
    print(f"ssomotion view: no display ({why}); rendering the 3D view and the maps off-screen to {out}", flush=True)
    return run_headless(opts, out)


def check_motions(opts: ViewOptions) -> None:
    """Read ``second`` and check ``frame`` against ``motion`` before any window opens: a file
    that is not a motion, or a frame past the motion's end, is one line (:class:`SSOMotionError`)."""
    from viewer.motion import load_motion

    if opts.second is not None:
        load_motion(opts.second)
    if opts.frame is not None and opts.motion is not None:
        n = len(load_motion(opts.motion))
        if not 1 <= opts.frame <= n:
            raise SSOMotionError(f"--frame {opts.frame}: {opts.motion} has {n} frames (1..{n})")


def scene_of_motion(path: Path) -> Path | None:
    """The ``scene`` a motion file names, when it is an existing file (None otherwise)."""
    from viewer.motion import load_motion

    scene = load_motion(path).meta.get("scene")
    if isinstance(scene, str) and scene and Path(scene).exists():
        log.info("opening the motion's scene %s", scene)
        return Path(scene)
    return None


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


def apply_setup(session, opts: ViewOptions) -> None:
    """Apply the start / goal / task / instruction / map modes of ``opts`` (after the scene
    loaded); raises :class:`SSOMotionError` with the session's message on a bad value."""
    from ssomotion.occupancy.triplane import PLANES

    steps = []
    if opts.start is not None:
        steps.append(lambda: session.set_start(*opts.start))
    if opts.goal is not None:
        steps.append(lambda: session.set_goal(opts.goal))
    if opts.task is not None:
        steps.append(lambda: session.set_task(*opts.task))
    if opts.maps:
        modes = opts.maps * len(PLANES) if len(opts.maps) == 1 else opts.maps
        steps.append(lambda: all(session.set_map_mode(p, m) for p, m in zip(PLANES, modes)))
    for step in steps:
        if not step():
            raise SSOMotionError(session.status.text)
    if opts.instruction is not None:
        session.set_instruction(opts.instruction)


def run_window(opts: ViewOptions) -> int:
    from viewer.body import preload

    preload()  # torch before any GL context (see viewer.body.preload)
    if os.environ.get("DISPLAY") and not os.environ.get("QT_QPA_PLATFORM"):
        os.environ["QT_QPA_PLATFORM"] = "xcb"
    from PySide6.QtWidgets import QApplication

    from viewer.window import MainWindow, qimage_to_array

    app = QApplication.instance() or QApplication(["ssomotion view"])
    from viewer.layout import LayoutStore

    session = _session(opts.checkpoint)
    # the user's remembered dock layout in interactive runs; screenshots keep the default one
    win = MainWindow(session, opts.size, layout=LayoutStore.default() if opts.screenshot is None else None)
    win.show()
    if opts.screenshot is None:
        def after_scene() -> None:
            try:
                apply_setup(session, opts)
            except SSOMotionError:
                pass  # the message is in the status bar

            def after_motion() -> None:
                if opts.frame is not None:
                    session.seek(opts.frame - 1)
                if opts.second is not None:
                    win.load_second(opts.second)

            if opts.motion is not None:
                win.load_motion(opts.motion, then=after_motion)
            else:
                after_motion()
            raise_tab(win, opts.tab)

        win.load_scene(opts.scene, then=after_scene)
        return int(app.exec())
    try:
        _load_blocking(win, opts)
        path = Path(opts.screenshot)
        img = win.grab_window()
        arr = qimage_to_array(img)
        o = win.plotter.mapTo(win, win.plotter.rect().topLeft())
        area = arr[o.y() : o.y() + win.plotter.height(), o.x() : o.x() + win.plotter.width()]
        if area.std() < 1.0:
            raise SSOMotionError(f"screenshot {path}: the 3D view rendered as a uniform image (no OpenGL?)")
        if win.save_screenshot(path) is None:
            raise SSOMotionError(session.status.text)
        print(f"wrote {path} ({img.width()}x{img.height()}, scene {session.scene_name})")
        return 0
    finally:
        win.close()  # releases the 3D view's GL context and its X display connection
        app.processEvents()


def _load_blocking(win, opts: ViewOptions) -> None:
    s = win.session
    win.load_scene(opts.scene)
    win.wait_idle()
    if s.prepared is None:
        raise SSOMotionError(s.status.text or "could not load the scene")
    if opts.motion is not None:
        win.load_motion(opts.motion)
        win.wait_idle()
        if s.motion is None:
            raise SSOMotionError(s.status.text or f"could not load {opts.motion}")
    if opts.second is not None:
        win.load_second(opts.second)
        win.wait_idle()
        if win.compare.motion is None:
            raise SSOMotionError(s.status.text or f"could not load {opts.second}")
    apply_setup(s, opts)
    seek_frame(s, opts)
    win.wait_idle()
    raise_tab(win, opts.tab)
    win.wait_idle()


def seek_frame(session, opts: ViewOptions) -> None:
    """Show motion frame ``opts.frame`` (1-based); raises :class:`SSOMotionError` past the motion's end."""
    if opts.frame is None or session.motion is None:
        return
    n = len(session.motion)
    if not 1 <= opts.frame <= n:
        raise SSOMotionError(f"--frame {opts.frame}: {opts.motion} has {n} frames (1..{n})")
    session.seek(opts.frame - 1)


def raise_tab(win, tab: str | None) -> None:
    """Bring the controls or the maps dock to the front (matters when they share a tabbed column)."""
    if tab is not None:
        (win.maps_dock if tab == "maps" else win.controls_dock).raise_()


def run_headless(opts: ViewOptions, out: Path) -> int:
    """Off-screen render of the 3D view beside the contact sheet, to ``out``."""
    import tempfile

    from PIL import Image

    from ssomotion.io import atomic_path
    from ssomotion.occupancy.sheet import contact_sheet
    from viewer.body import preload
    from viewer.renderables import render_offscreen

    preload()
    s = _session(opts.checkpoint)
    if not s.load_scene(opts.scene):
        raise SSOMotionError(s.status.text)
    if opts.motion is not None and not s.load_motion(opts.motion):
        raise SSOMotionError(s.status.text)
    ghost = []
    if opts.second is not None:
        from viewer.compare import Comparison, GhostBody, prepare_second

        comparison = Comparison(s)
        comparison.apply(prepare_second(s, opts.second))
        ghost.append(GhostBody(comparison))
    apply_setup(s, opts)
    seek_frame(s, opts)
    view = render_offscreen(s, opts.size, extra=ghost)
    with tempfile.TemporaryDirectory() as tmp:
        sheet = Image.open(contact_sheet(s.maps, Path(tmp) / "sheet.png")).convert("RGB")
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
