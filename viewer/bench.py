"""Viewer speed: the real Qt main window of ``ssomotion view`` at 1280 x 800 on the demo room.

* ``fps``: frames per second while playing a motion (a seeded synthetic walk placed in the
  demo room, posed with the body model), counting all the per-frame work of playback: the
  body update (posing, penetration measure), the six tri-plane maps and their panels, the
  3D view's actors, one VTK render, the timeline / penetration / control widgets and Qt's
  event processing (painting). Frames are played back to back (what the play timer does
  for each frame: the session seeks, the window flushes once, Qt processes its events),
  so the number is what the window can sustain, not capped at the motion's 30 fps.
* ``panels_ms``: median time of one map-panel refresh: compute the six tri-plane maps for the
  current body frame and show them in the six panels (images set and painted).

Without an X display a private Xvfb is started for the run and stopped afterwards (as
``scripts/with-display.sh`` does). Qt and pyvista are imported only when the measurement
runs, so ``ssomotion bench viewer`` can say what is missing in one line.
"""

from __future__ import annotations

import json
import logging
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ssomotion.body.heading import heading_of
from ssomotion.conventions import FPS
from ssomotion.errors import SSOMotionError

log = logging.getLogger(__name__)

FPS_TARGET = 15.0
PANELS_TARGET_MS = 10.0
#: The walk of the bench, through the free floor of the demo room (x, y metres).
DEMO_WALK_PATH = ((-0.30, -0.25), (0.35, -0.35), (0.55, 0.40), (0.30, 1.20), (-0.40, 1.25))


@dataclass(frozen=True)
class ViewerBenchConfig:
    """``frames``: played frames timed; ``size``: window size; ``panel_repeats``: panel
    refreshes timed (median); ``warmup``: frames played before the timings."""

    frames: int = 150
    size: tuple[int, int] = (1280, 800)
    panel_repeats: int = 30
    warmup: int = 10
    seed: int = 0


def demo_walk(body, seed: int = 0) -> np.ndarray:
    """``(T, 69) float32`` a synthetic walk along :data:`DEMO_WALK_PATH` in the demo room's
    world (soles on its floor). ``body`` is a viewer body poser; without a body model (the
    stand-in capsule) the walk is a glide of standing poses along the same path."""
    path = np.asarray(DEMO_WALK_PATH, np.float64)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])  # arc length, m

    def along(n: int) -> np.ndarray:
        return np.stack([np.interp(np.linspace(0, s[-1], n), s, path[:, k]) for k in range(2)], 1)

    model = getattr(body, "model", None)
    if model is not None:
        from ssomotion.data import synthetic as syn
        from ssomotion.data.posing import BodyGeometry

        motion = syn.walk(np.random.default_rng(seed), BodyGeometry.of(model), path=along(80))
        return np.asarray(motion.params, np.float32)
    xy = along(max(2, int(s[-1] / 1.0 * 30)))
    d = np.gradient(xy, axis=0)
    heads = np.degrees(heading_of(d))
    return np.stack([body.stand_params(x, y, 0.0, h) for (x, y), h in zip(xy, heads)]).astype(np.float32)


def run_viewer_bench(cfg: ViewerBenchConfig = ViewerBenchConfig(), progress: bool = True) -> dict:
    """Measure the window (on this display, else on a private Xvfb). Returns ``fps``,
    ``panels_ms``, ``frame_ms`` (median), the per-stage medians ``stages_ms``, resolution,
    frames and the targets."""
    import importlib.util

    missing = [m for m in ("PySide6", "pyvista", "vtkmodules") if importlib.util.find_spec(m) is None]
    if missing:
        raise SSOMotionError(f"bench viewer needs the viewer's packages (pip install -e '.[viewer]'): missing {', '.join(missing)}")
    from viewer.display import PrivateXvfb, have_display
    if have_display():
        return _measure(cfg, progress)
    if not PrivateXvfb.available():
        raise SSOMotionError("bench viewer: no X display (DISPLAY is not set) and Xvfb is not installed")
    w, h = cfg.size
    with PrivateXvfb((max(1600, w + 64), max(1000, h + 64))) as x:
        _say(progress, f"bench viewer: no display; started a private Xvfb on {x.display} (pid {x.proc.pid})")
        return _measure_in_child(cfg, x.display, progress)


def _measure_in_child(cfg: ViewerBenchConfig, display: str, progress: bool) -> dict:
    """Run the measurement in a child process on ``display``: Qt's X connection must close
    before the private Xvfb stops (Qt aborts the process when its X server goes away)."""
    import ssomotion

    root = str(Path(ssomotion.__file__).resolve().parents[1])
    env = dict(os.environ, DISPLAY=display, QT_QPA_PLATFORM="xcb",
               PYTHONPATH=os.pathsep.join([root, *filter(None, [os.environ.get("PYTHONPATH")])]))
    cmd = [sys.executable, "-m", "ssomotion", "bench", "viewer", "--json", "--frames", str(cfg.frames),
           "--panel-repeats", str(cfg.panel_repeats), "--size", f"{cfg.size[0]}x{cfg.size[1]}"]
    _say(progress, f"bench viewer: measuring on {display} (child process)")
    r = subprocess.run(cmd, env=env, capture_output=True, text=True)
    lines = r.stdout.strip().splitlines()
    if r.returncode != 0 or not lines:
        why = (r.stderr.strip().splitlines() or [f"exit code {r.returncode}"])[-1]
        raise SSOMotionError(f"bench viewer on the private Xvfb {display}: {why}")
    return json.loads(lines[-1])


def _say(progress: bool, text: str) -> None:
    if progress:
        print(text, flush=True)


def _measure(cfg: ViewerBenchConfig, progress: bool) -> dict:
    from viewer.body import preload

    preload()  # torch before any OpenGL context (see viewer.body.preload)
    import torch

    torch.set_num_threads(1)  # one body per frame: threads only add latency (see viewer.app)
    if os.environ.get("DISPLAY") and not os.environ.get("QT_QPA_PLATFORM"):
        os.environ["QT_QPA_PLATFORM"] = "xcb"
    from PySide6.QtTest import QTest
    from PySide6.QtWidgets import QApplication

    from viewer.session import Session
    from viewer.window import MainWindow

    app = QApplication.instance() or QApplication(["ssomotion bench viewer"])
    session = Session()
    win = MainWindow(session, cfg.size)
    try:
        win.show()
        QTest.qWaitForWindowExposed(win)
        _say(progress, f"bench viewer: loading the demo room and the body model at {cfg.size[0]}x{cfg.size[1]}")
        if not win.load_scene(None) or not win.wait_idle(300) or session.prepared is None:
            raise SSOMotionError(f"bench viewer: could not load the demo room ({session.status.text})")
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "bench_walk.npz"
            from ssomotion.body.motion import Motion
            from ssomotion.body.motion_file import write_motion_file

            write_motion_file(path, Motion(demo_walk(session.body, cfg.seed), fps=FPS, source="bench viewer: demo walk"))
            if not win.load_motion(path) or not win.wait_idle(120) or session.motion is None:
                raise SSOMotionError(f"bench viewer: could not load the walk ({session.status.text})")
        n = session.num_frames
        _say(progress, f"bench viewer: playing a {n}-frame synthetic walk ({session.body.describe()}) on "
                       f"{session.scene_name}, {cfg.frames} frames timed")
        rw = win.plotter.render_window
        gl = _gl_name(win)

        def frame(i: int) -> dict[str, float]:
            t0 = time.perf_counter()
            session.seek(i % n)
            session.body_state  # noqa: B018 - posing + penetration measure
            t1 = time.perf_counter()
            session.maps  # noqa: B018 - the six tri-plane maps
            t2 = time.perf_counter()
            win.flush()  # actors, panels, timeline, controls, one render
            t3 = time.perf_counter()
            app.processEvents()  # painting, timers
            t4 = time.perf_counter()
            stages = {"body": t1 - t0, "maps": t2 - t1}
            parts = getattr(win, "last_flush_ms", None)  # view / panels / widgets / render, when the window says
            stages.update({k: v / 1e3 for k, v in parts.items()} if parts else {"flush": t3 - t2})
            stages.update(events=t4 - t3, total=t4 - t0)
            return stages

        # the walk starts and ends standing still: play from where it starts moving (and on,
        # looping), as a user watching it would; a standing frame reuses the previous maps
        pelvis = session.motion.joints[:, 0]
        moving = np.flatnonzero(np.linalg.norm(pelvis - pelvis[0], axis=1) > 0.01)
        first = int(moving[0]) if len(moving) else 0
        for k in range(cfg.warmup):
            frame(first + k)
        session.seek(first)
        win.flush()
        app.processEvents()
        t_start = time.perf_counter()
        per = [frame(first + k + 1) for k in range(cfg.frames)]
        wall = time.perf_counter() - t_start
        fps = cfg.frames / wall
        stages = {k: round(1e3 * statistics.median(p[k] for p in per), 2) for k in per[0]}
        # one map-panel refresh: maps of a new body frame + the six panels set and painted
        panel_t = []
        order = _distinct_frames(pelvis, cfg.panel_repeats)
        for i in order:
            session.seek(int(i))
            session.body_state  # noqa: B018 - not part of a panel refresh
            t0 = time.perf_counter()
            session.maps  # noqa: B018
            win.maps_panel.refresh(session)
            win.maps_panel.repaint()
            panel_t.append(time.perf_counter() - t0)
            win.flush()
            app.processEvents()
        panels_ms = 1e3 * statistics.median(panel_t)
        return {
            "fps": round(fps, 2),
            "panels_ms": round(panels_ms, 3),
            "frame_ms": round(1e3 * statistics.median(p["total"] for p in per), 2),
            "stages_ms": stages,
            "resolution": [int(win.width()), int(win.height())],
            "view_pixels": [int(rw.GetSize()[0]), int(rw.GetSize()[1])],
            "frames": cfg.frames,
            "motion_frames": n,
            "scene": session.scene_name,
            "body": session.body.describe(),
            "gl": gl,
            "targets": {"fps": FPS_TARGET, "panels_ms": PANELS_TARGET_MS},
            "meets_targets": bool(fps >= FPS_TARGET and panels_ms <= PANELS_TARGET_MS),
        }
    finally:
        win.close()
        app.processEvents()


def _distinct_frames(pelvis: np.ndarray, n: int) -> list[int]:
    """``n`` frame indices, each with its pelvis at least 1 cm from the previous one's (so
    every panel refresh computes new maps), cycling through the motion."""
    out: list[int] = []
    last = None
    for k in range(max(n, 1) * 50):
        i = (k * 7 + 3) % len(pelvis)
        if last is None or np.linalg.norm(pelvis[i] - pelvis[last]) > 0.01:
            out.append(i)
            last = i
            if len(out) == n:
                break
    return out


def _gl_name(win) -> str:
    try:
        caps = win.plotter.render_window.ReportCapabilities()
    except Exception:
        return "unknown"
    for line in caps.splitlines():
        if line.lower().strip().startswith("opengl renderer string"):
            return line.split(":", 1)[-1].strip()
    return "unknown"
