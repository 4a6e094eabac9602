"""The Qt main window: a ``pyvistaqt.QtInteractor`` (the 3D :class:`~viewer.renderables.SceneView`)
with docks for the controls, the tri-plane maps and the timeline, and a status bar.

It only wires widgets to the :class:`~viewer.session.Session`: session changes are
collected and applied at most once per display frame (:attr:`MainWindow.frame_interval_ms`),
so maps and the 3D view follow playback and start-pose drags without piling up work.
"""

from __future__ import annotations

import logging
import time
from datetime import datetime
from pathlib import Path

import numpy as np
from PySide6.QtCore import QEvent, QObject, QPoint, Qt, QTimer
from PySide6.QtGui import QAction, QImage, QKeySequence, QPainter, QShortcut
from PySide6.QtWidgets import QDockWidget, QFileDialog, QLabel, QMainWindow, QMenu, QScrollArea, QWidget

from ssomotion.errors import SSOMotionError
from ssomotion.render.camera import FollowCamera, apply_camera
from ssomotion.synthesis.events import DenoiseStepEvent
from viewer.compare import Comparison, GhostBody, prepare_second, synthesize_second
from viewer.layout import LayoutStore, apply_default_layout
from viewer.recorder import VideoRecorder
from viewer.renderables import ALL_CHANGES, SceneView
from viewer.session import Change, ClickTracker, Session, prepare_motion, prepare_scene
from viewer.widgets import ControlsPanel, MapsPanel, PenetrationPanel, TimelinePanel
from viewer.worker import Worker

log = logging.getLogger(__name__)

#: Start heading step of Shift+Left / Shift+Right, degrees.
HEADING_STEP = 5.0


class MainWindow(QMainWindow):
    """The viewer window over ``session``; ``layout``: where the dock layout is remembered
    between runs (None: the default layout, nothing saved; see :mod:`viewer.layout`)."""

    frame_interval_ms = 16

    def __init__(self, session: Session, size: tuple[int, int] = (1600, 1000), layout: LayoutStore | None = None):
        super().__init__()
        from viewer.interactor import make_interactor

        self.session = session
        self.setWindowTitle("SSOMotion viewer")
        self.resize(*size)
        # a native child window on X11 (no OpenGL composition of the whole window per frame)
        self.plotter = make_interactor(self)
        self.setCentralWidget(self.plotter)
        self.view = SceneView(self.plotter, session)
        self.compare = Comparison(session)
        self.ghost = GhostBody(self.compare)
        self.view.renderables.insert(self.view.renderables.index(self.view.body) + 1, self.ghost)
        #: the follow camera (key F) while on, else None
        self.follow: FollowCamera | None = None
        self.recorder: VideoRecorder | None = None
        self._to_end = False  # "Synthesize to the end" runs round after round until this is cleared
        self.layout_store = layout
        self.tracker = ClickTracker()
        self._shift_drag = False
        self._pending: set[Change] = set()
        self._last_flush = 0.0
        self._flush_timer = QTimer(self)
        self._flush_timer.setSingleShot(True)
        self._flush_timer.timeout.connect(self.flush)
        self._play_timer = QTimer(self)
        self._play_timer.setInterval(self.frame_interval_ms)
        self._play_timer.timeout.connect(self._tick)
        self._last_tick = time.perf_counter()
        self.worker: Worker | None = None
        self._after_job = []
        #: durations of the last :meth:`flush` by stage (actors, map panels, other widgets, render), ms
        self.last_flush_ms: dict[str, float] = {}

        self.controls = ControlsPanel(session)
        self.maps_panel = MapsPanel(session)
        self.timeline = TimelinePanel(session)
        self.penetration_panel = PenetrationPanel(session)
        self.controls_dock = self._dock("Scene and task", self.controls, Qt.DockWidgetArea.LeftDockWidgetArea, scroll=True)
        self.maps_dock = self._dock("Tri-plane maps (live, body frame)", self.maps_panel, Qt.DockWidgetArea.RightDockWidgetArea,
                                    scroll=True)
        for d in (self.controls_dock, self.maps_dock):  # collapsible (View menu brings them back), movable, tabbable
            d.setFeatures(d.features() | QDockWidget.DockWidgetFeature.DockWidgetClosable)
        timeline = self._dock("Timeline", self.timeline, Qt.DockWidgetArea.BottomDockWidgetArea)
        timeline.setTitleBarWidget(QWidget())  # no title row: the timeline is one line
        self.penetration_dock = self._dock("Penetration", self.penetration_panel, Qt.DockWidgetArea.BottomDockWidgetArea)
        self.penetration_dock.setTitleBarWidget(QWidget())  # the panel names itself
        self.splitDockWidget(timeline, self.penetration_dock, Qt.Orientation.Vertical)  # under the timeline
        self.penetration_dock.setVisible(False)  # shown while a motion is loaded
        self.controls.open_scene.connect(self.ask_open_scene)
        self.controls.open_motion.connect(self.ask_open_motion)
        self.controls.synthesize.connect(self.synthesize)
        self.controls.synthesize_to_end.connect(self.synthesize_to_end)
        self.controls.open_second.connect(self.ask_open_second)
        self.controls.synthesize_second.connect(self.synthesize_second)
        self.controls.clear_second.connect(self.compare.clear)
        self.controls.step_round.connect(self.step_round)
        self.controls.step_denoise.connect(self.step_denoise)
        self.timeline.cancel.connect(self.cancel_job)
        self.status_label = QLabel()
        self.statusBar().addWidget(self.status_label, 1)
        self._shortcuts()
        from viewer.menus import build_menus

        build_menus(self)
        self.tabbed_layout = apply_default_layout(self, self.controls_dock, self.maps_dock)
        self.layout_restored = layout is not None and layout.restore(self)
        self.plotter.installEventFilter(self)
        self.plotter.iren.add_observer("EndInteractionEvent", lambda *_: self._camera_moved())
        self._still_aa_only: bool | None = None  # decided once the GL context exists (showEvent)
        self._unsubscribe = session.subscribe(self._on_change)
        self._on_change(Change.STATUS)
        self._pending |= set(ALL_CHANGES)
        self.flush()

    def showEvent(self, ev) -> None:
        super().showEvent(ev)
        if self._still_aa_only is None:
            # anti-aliasing while interacting on a GPU; on software OpenGL only for screenshots,
            # and cheaper lighting / blending there (see SceneView.tune_for_software_gl)
            self._still_aa_only = self.view.software_gl()
            self.view.set_antialiasing(not self._still_aa_only)
            if self._still_aa_only:
                self.view.tune_for_software_gl()

    def closeEvent(self, ev) -> None:
        """Stop following the session and release the 3D view's OpenGL resources."""
        super().closeEvent(ev)
        if ev.isAccepted():
            if self.layout_store is not None:
                self.layout_store.save(self)
            self._unsubscribe()
            self._play_timer.stop()
            self._flush_timer.stop()
            self._pending.clear()
            self.plotter.close()

    def _dock(self, title: str, widget, area, scroll: bool = False) -> QDockWidget:
        dock = QDockWidget(title, self)
        dock.setObjectName(title)
        dock.setFeatures(QDockWidget.DockWidgetFeature.DockWidgetMovable | QDockWidget.DockWidgetFeature.DockWidgetFloatable)
        if scroll:
            area_widget = QScrollArea()
            area_widget.setWidget(widget)
            area_widget.setWidgetResizable(True)
            area_widget.setHorizontalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
            area_widget.setMinimumWidth(widget.sizeHint().width() + 18)
            dock.setWidget(area_widget)
        else:
            dock.setWidget(widget)
        self.addDockWidget(area, dock)
        return dock

    # ------------------------------------------------------------------ keyboard
    def _shortcuts(self) -> None:
        s = self.session
        keys = {
            "Space": s.toggle_play,
            "Left": lambda: s.step(-1),
            "Right": lambda: s.step(1),
            "Shift+Left": lambda: s.rotate_start(HEADING_STEP),
            "Shift+Right": lambda: s.rotate_start(-HEADING_STEP),
            "N": self.step_round,
            "Shift+N": self.synthesize_to_end,
            "F": self.toggle_follow,
            "D": self.step_denoise,
            "R": self.reset,
            "P": self.save_screenshot,
        }
        self.shortcuts = {}
        for key, fn in keys.items():
            sc = QShortcut(QKeySequence(key), self)
            sc.setContext(Qt.ShortcutContext.WindowShortcut)
            sc.activated.connect(fn)
            self.shortcuts[key] = sc

    def default_layout(self) -> None:
        """Put the docks back where :func:`viewer.layout.apply_default_layout` puts them."""
        self.tabbed_layout = apply_default_layout(self, self.controls_dock, self.maps_dock)

    def reset(self) -> None:
        self.session.reset()
        self.view.reset_camera()
        self._schedule({Change.FRAME})

    # ------------------------------------------------------------------ mouse on the 3D view
    def eventFilter(self, obj: QObject, ev: QEvent) -> bool:
        if obj is not self.plotter:
            return False
        t = ev.type()
        if t in (QEvent.Type.KeyPress, QEvent.Type.KeyRelease):
            return True  # no VTK key bindings (q / e quit, w wireframe, ...): the window's shortcuts rule
        if t == QEvent.Type.MouseButtonPress and ev.button() == Qt.MouseButton.LeftButton:
            p = ev.position()
            shift = bool(ev.modifiers() & Qt.KeyboardModifier.ShiftModifier)
            self.tracker.press(p.x(), p.y(), "left", shift)
            if shift:
                self._shift_drag = True
                self._click_at(p.x(), p.y(), shift=True)
                return True
            return False
        if t == QEvent.Type.MouseMove and self.tracker.pressed:
            p = ev.position()
            dragging = self.tracker.move(p.x(), p.y())
            if self._shift_drag:
                if dragging:
                    point = self._floor_point_at(p.x(), p.y())
                    if point is not None:
                        self.session.aim_start(point)
                return True
            return False
        if t == QEvent.Type.MouseButtonRelease and ev.button() == Qt.MouseButton.LeftButton:
            p = ev.position()
            click = self.tracker.release(p.x(), p.y())
            if self._shift_drag:
                self._shift_drag = False
                return True
            if click is not None:
                QTimer.singleShot(0, lambda: self._click_at(click.x, click.y, shift=False))
            return False
        if t == QEvent.Type.MouseButtonRelease or t == QEvent.Type.Wheel:
            QTimer.singleShot(0, self._camera_moved)
        return False

    def display_point(self, x: float, y: float) -> tuple[float, float]:
        """Widget (logical, top-left origin) -> VTK display pixel (bottom-left origin)."""
        r = self.plotter.devicePixelRatioF()
        return x * r, (self.plotter.height() - y) * r - 1

    def widget_point(self, world) -> QPoint:
        """Inverse of :meth:`display_point` for a world point (tests, menus)."""
        dx, dy = self.view.world_to_display(world)
        r = self.plotter.devicePixelRatioF()
        return QPoint(int(round(dx / r)), int(round(self.plotter.height() - (dy + 1) / r)))

    def _ray_at(self, x: float, y: float):
        return self.view.display_ray(*self.display_point(x, y))

    def _floor_point_at(self, x: float, y: float) -> np.ndarray | None:
        """Where the pointer's ray meets the start's floor plane (None: ray parallel / upward)."""
        o, d = self._ray_at(x, y)
        if d[2] > -1e-6:
            return None
        return o + (self.session.start.floor_z - o[2]) / d[2] * d

    def _click_at(self, x: float, y: float, shift: bool):
        o, d = self._ray_at(x, y)
        result = self.session.click(o, d, shift=shift, hidden=self.view.hidden_faces())
        if result.kind == "object":
            self._task_menu(result, QPoint(int(x), int(y)))
        return result

    def _task_menu(self, result, pos: QPoint) -> None:
        menu = QMenu(self)
        menu.setTitle(self.session.target_name(result.hit))
        header = menu.addAction(self.session.target_name(result.hit))
        header.setEnabled(False)
        menu.addSeparator()
        for opt in result.options:
            act = QAction(opt.text, menu)
            act.setEnabled(opt.enabled)
            act.triggered.connect(lambda _=False, a=opt.action, h=result.hit: self.session.choose_task(a, h))
            menu.addAction(act)
        self.task_menu = menu
        menu.popup(self.plotter.mapToGlobal(pos))

    def _camera_moved(self) -> None:
        if self.follow is not None:  # the user turned the view: follow from there
            cam = self.plotter.camera
            self.follow.keep_direction(np.asarray(cam.position) - np.asarray(cam.focal_point))
        self.view.on_camera_moved()
        self.plotter.render()

    # ------------------------------------------------------------------ follow camera
    def toggle_follow(self) -> bool:
        """Switch the follow camera on (from the current view direction) or off; returns its state."""
        if self.follow is None:
            self.follow = FollowCamera()
            cam = self.plotter.camera
            self.follow.keep_direction(np.asarray(cam.position) - np.asarray(cam.focal_point))
            self.session.info("follow camera on (F: off)")
            self._schedule({Change.FRAME})
        else:
            self.follow = None
            self.session.info("follow camera off")
        if hasattr(self, "follow_action"):
            self.follow_action.setChecked(self.follow is not None)
        return self.follow is not None

    def _place_follow_camera(self) -> None:
        """Put the camera on the body shown now (see :mod:`ssomotion.render.camera`)."""
        s = self.session
        if self.follow is None or s.prepared is None:
            return
        verts = s.body_state.vertices
        w, h = self.plotter.window_size
        pos, focal = self.follow.place(s.occupancy, verts.min(0), verts.max(0), self.plotter.camera.view_angle, w / max(h, 1))
        apply_camera(self.plotter, pos, focal)
        self.view.on_camera_moved()

    # ------------------------------------------------------------------ change handling
    def _on_change(self, change: Change) -> None:
        if change == Change.STATUS:
            st = self.session.status
            self.status_label.setText(st.text)
            self.status_label.setStyleSheet("color: #c1121f; font-weight: bold;" if st.is_error else "")
        if change == Change.PLAYBACK:
            self._sync_play_timer()
        self._schedule({change})

    def _schedule(self, changes: set[Change]) -> None:
        self._pending |= changes
        if not self._flush_timer.isActive():
            wait = self.frame_interval_ms - (time.perf_counter() - self._last_flush) * 1000
            self._flush_timer.start(max(0, int(wait)))

    def flush(self) -> None:
        """Apply the pending changes to the 3D view and the panels (once per display frame)."""
        changes, self._pending = frozenset(self._pending), set()
        self._last_flush = time.perf_counter()
        if not changes or getattr(self.plotter, "_closed", False):
            return
        t0 = time.perf_counter()
        t1 = t2 = t0
        try:
            if self.follow is not None and changes & {Change.FRAME, Change.MOTION, Change.SCENE, Change.START}:
                self._place_follow_camera()
            self.view.sync(changes)
            t1 = time.perf_counter()
            if changes & {Change.FRAME, Change.SCENE, Change.DISPLAY, Change.START, Change.MOTION}:
                self.maps_panel.refresh(self.session)
            t2 = time.perf_counter()
            if changes & {Change.MOTION, Change.FRAME, Change.PLAYBACK, Change.SCENE}:
                self.timeline.refresh(self.session)
            if changes & {Change.MOTION, Change.FRAME, Change.SCENE, Change.LAYERS, Change.ROLLOUT, Change.COMPARE}:
                shown = self.session.motion is not None or self.compare.motion is not None
                show = shown and self.session.layers["penetration"]
                if self.penetration_dock.isVisible() != show:
                    self.penetration_dock.setVisible(show)
                if show:
                    self.penetration_panel.refresh(self.session)
                    b = self.compare.frame_index()
                    self.penetration_panel.refresh_second(self.compare.profile, -1 if b is None else b, self.compare.label)
            if Change.COMPARE in changes:
                self.controls.second_label.setText(f"B (ghost): {self.compare.label}, {len(self.compare.motion)} frames"
                                                   if self.compare.motion is not None else "B: none")
                self.controls.clear_second_btn.setEnabled(self.compare.motion is not None)
            self.controls.refresh(self.session)
        except SSOMotionError as e:
            self.session.error(str(e))
        t3 = time.perf_counter()
        self.plotter.render()
        t4 = time.perf_counter()
        self.last_flush_ms = {"view": 1e3 * (t1 - t0), "panels": 1e3 * (t2 - t1), "widgets": 1e3 * (t3 - t2),
                              "render": 1e3 * (t4 - t3)}

    def _sync_play_timer(self) -> None:
        if self.session.playing and not self._play_timer.isActive():
            self._last_tick = time.perf_counter()
            self._play_timer.start()
        elif not self.session.playing:
            self._play_timer.stop()

    def _tick(self) -> None:
        now = time.perf_counter()
        self.session.advance(now - self._last_tick)
        self._last_tick = now

    # ------------------------------------------------------------------ background jobs
    @property
    def busy(self) -> bool:
        return self.worker is not None or self.recorder is not None

    def _refuse_if_busy(self) -> bool:
        if self.worker is not None or self.recorder is not None:
            what = self.worker.name if self.worker is not None else "recording a video"
            self.session.error(f"busy with {what}; wait or Cancel")
            return True
        return False

    def run_job(self, name: str, fn, on_done, partial_on_cancel: bool = False) -> bool:
        """Run ``fn(progress, cancelled)`` on a worker thread; ``on_done(result)`` on this one
        (also after Cancel when ``partial_on_cancel``: ``fn`` then returns what it has)."""
        if self._refuse_if_busy():
            return False
        w = Worker(name, fn, self, partial_on_cancel=partial_on_cancel)
        self.worker = w
        self.timeline.set_busy(name, 0.0)

        def finish() -> None:
            self.worker = None
            self.timeline.set_busy(None)

        def done(result) -> None:
            finish()
            try:
                on_done(result)
            except SSOMotionError as e:
                self.session.error(f"{name}: {e}")

        def failed(e) -> None:
            finish()
            self.session.error(f"{name}: {e}" if isinstance(e, SSOMotionError) else f"{name}: internal error {type(e).__name__}: {e}")

        def cancelled() -> None:
            finish()
            self.session.info(f"{name}: cancelled (state kept)")

        # freed once its thread has ended, not when its result arrives: ``done`` may chain the
        # next job (scene, then motion, then B) while this thread is still returning from run()
        w.finished.connect(w.deleteLater)
        w.progress.connect(lambda f, t: self.timeline.set_busy(t, f))
        w.done.connect(done)
        w.failed.connect(failed)
        w.cancelled.connect(cancelled)
        w.start()
        return True

    def cancel_job(self) -> None:
        self._to_end = False
        if self.recorder is not None:
            self.recorder.cancel()
        if self.worker is not None:
            self.worker.cancel()
            self.timeline.set_busy("cancelling…", 1.0)

    def wait_idle(self, timeout_s: float = 120.0) -> bool:
        """Process events until no job runs and the view is up to date (scripts, tests)."""
        from PySide6.QtWidgets import QApplication

        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            QApplication.processEvents()
            if not self.busy and not self._to_end and not self._pending and not self._flush_timer.isActive():
                return True
            time.sleep(0.01)
        return False

    def load_scene(self, source, then=None) -> bool:
        """Load a scene (None: demo room) on a worker thread; the body model too on first use."""
        s = self.session

        def job(progress, cancelled):
            prepared = prepare_scene(source, progress, cancelled)
            if not s.body_loaded:
                progress(0.95, "loading the body model")
                from viewer.body import load_body_poser

                return prepared, load_body_poser()
            return prepared, None

        def done(result) -> None:
            prepared, body = result
            if body is not None:
                s.set_body(body)
            s.apply_scene(prepared)
            if then is not None:
                then()

        label = "loading " + (Path(source).name if source else "demo room")
        return self.run_job(label, job, done)

    def load_motion(self, path, then=None) -> bool:
        s = self.session

        def job(progress, cancelled):
            progress(0.1, f"reading {Path(path).name}")
            motion = prepare_motion(path, s.body)
            progress(0.5, "penetration of every frame")
            return motion, s.compute_penetration_profile(motion, cancelled)

        def done(result) -> None:
            motion, profile = result
            s.apply_motion(motion)
            s.set_penetration_profile(motion, profile)
            if then is not None:
                then()

        return self.run_job(f"loading {Path(path).name}", job, done)

    def ask_open_scene(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self, "Open scene or SSO", "",
                                              "Scenes and SSO (*.ply *.obj *.glb *.gltf *.off *.stl *.npz *.npy);;All files (*)")
        if path:
            self.load_scene(path)

    def ask_path(self, title: str, filters: str, save: bool = False) -> tuple[str, str]:
        """``(path, chosen filter)`` from a file dialog (Qt's own, not the desktop's: the same
        everywhere); ``("", "")`` when cancelled."""
        dlg = QFileDialog(self, title, "", filters)
        dlg.setOption(QFileDialog.Option.DontUseNativeDialog, True)
        dlg.setAcceptMode(QFileDialog.AcceptMode.AcceptSave if save else QFileDialog.AcceptMode.AcceptOpen)
        dlg.setFileMode(QFileDialog.FileMode.AnyFile if save else QFileDialog.FileMode.ExistingFile)
        self.file_dialog = dlg
        try:
            if not dlg.exec() or not dlg.selectedFiles():
                return "", ""
            return dlg.selectedFiles()[0], dlg.selectedNameFilter()
        finally:
            self.file_dialog = None

    def ask_open_motion(self) -> None:
        path, _ = self.ask_path("Open motion", "Motion (*.npz);;All files (*)")
        if path:
            self.load_motion(path)

    # ------------------------------------------------------------------ A/B comparison
    def ask_open_second(self) -> None:
        path, _ = self.ask_path("Open second motion (B)", "Motion (*.npz);;All files (*)")
        if path:
            self.load_second(path)

    def load_second(self, path) -> bool:
        """Read a motion into slot B (the ghost) on a worker thread, with its penetration."""
        return self.run_job(f"loading B {Path(path).name}",
                            lambda progress, cancelled: prepare_second(self.session, path, cancelled), self.compare.apply)

    def synthesize_second(self) -> bool:
        """Roll out the current start / goal / task again with the next seed, into slot B."""
        s = self.session
        if not s.can_synthesize:
            s.error(s.rollout_unavailable or "load a scene first")
            return False
        seed = self.compare.next_seed

        def done(second) -> None:
            self.compare.next_seed = seed + 1
            self.compare.apply(second)

        return self.run_job(f"synthesis B (seed {seed})",
                            lambda progress, cancelled: synthesize_second(s, seed, progress, cancelled), done)

    # ------------------------------------------------------------------ synthesis
    def synthesize(self) -> None:
        if self.session.start_rollout():
            self.step_round()

    def synthesize_to_end(self) -> bool:
        """Run every remaining round of the rollout (a new one when none runs), one worker
        job per round so the motion grows as it goes; Cancel stops it within the round (the
        rollout stays where it stopped: N and D continue it)."""
        s = self.session
        if self._refuse_if_busy():
            return False
        if (s.rollout is None or s.rollout.finished) and not s.start_rollout():
            return False
        self._to_end = True
        return self._pull_to_end()

    def _pull_to_end(self) -> bool:
        s = self.session
        if not self._to_end:  # cancelled between two rounds
            return False

        def job(progress, cancelled):
            def report(ev) -> None:
                if isinstance(ev, DenoiseStepEvent):
                    progress((ev.step + 1) / max(ev.num_steps, 1),
                             f"to the end: round {ev.round + 1}, step {ev.step + 1}/{ev.num_steps}")

            return s.pull_rollout("round", cancelled=cancelled, on_event=report)

        def apply(events) -> None:
            for ev in events:
                s.apply_rollout_event(ev)
            r = s.rollout
            if r is None or r.finished:
                self._to_end = False
            elif not self._to_end:
                s.info(f"synthesis to the end: cancelled in round {r.round + 1} (state kept; N / D continue)")
            else:
                QTimer.singleShot(0, self._pull_to_end)

        ok = self.run_job("synthesis (to the end)", job, apply, partial_on_cancel=True)
        if not ok:
            self._to_end = False
        return ok

    def step_round(self) -> None:
        s = self.session
        if s.rollout is None or s.rollout.finished:
            s.step_round()  # review the rounds of a loaded motion
            return
        self._pull("round")

    def step_denoise(self) -> None:
        s = self.session
        if s.rollout is None or s.rollout.finished:
            s.info(s.rollout_unavailable or "press Synthesize first")
            return
        self._pull("step")

    def _pull(self, until: str) -> None:
        s = self.session

        def apply(events) -> None:
            for ev in events:
                s.apply_rollout_event(ev)

        self.run_job(f"synthesis ({until})", lambda progress, cancelled: s.pull_rollout(until), apply)

    # ------------------------------------------------------------------ video, export
    def ask_record_video(self) -> None:
        path, _ = self.ask_path("Record video", "MP4 video (*.mp4)", save=True)
        if path:
            self.record_video(path if path.lower().endswith(".mp4") else path + ".mp4")

    def record_video(self, path) -> bool:
        """Render the current view over every frame of the motion into ``path`` (mp4), on
        this thread one frame per event-loop turn, with progress and Cancel."""
        s = self.session
        if self._refuse_if_busy():
            return False
        if s.motion is None:
            s.error("Record video: load or synthesise a motion first")
            return False
        s.pause()
        keep = (s.frame_index, s.showing)

        def render(i: int) -> np.ndarray:
            s.seek(i)
            self.flush()
            return self.plotter.screenshot(return_img=True, transparent_background=False)

        rec = VideoRecorder(path, range(len(s.motion)), s.motion.fps, render, self)
        self.recorder = rec
        self.timeline.set_busy("recording", 0.0)
        rec.progress.connect(lambda f, t: self.timeline.set_busy(t, f))

        def finished(out, message) -> None:
            self.recorder = None
            self.timeline.set_busy(None)
            rec.deleteLater()
            if s.motion is not None:
                s.seek(keep[0]) if keep[1] == "motion" else s.reset()
            s.info(message) if out is not None or "cancelled" in message else s.error(message)

        rec.finished.connect(finished)
        try:
            rec.start()
        except (OSError, RuntimeError) as e:  # no ffmpeg, an unwritable folder
            self.recorder = None
            self.timeline.set_busy(None)
            s.error(f"Record video {path}: {e}")
            return False
        return True

    def ask_export_motion(self) -> None:
        filters = "AMASS SMPL-X (*.npz);;BVH, Z up (*.bvh);;BVH, Y up for Blender (*.bvh)"
        path, chosen = self.ask_path("Export motion", filters, save=True)
        if path:
            up = "y" if "Y up" in chosen else "z"
            if not Path(path).suffix:
                path += ".bvh" if "BVH" in chosen else ".npz"
            self.export_motion(path, up)

    def export_motion(self, path, up: str = "z") -> bool:
        """Write the motion shown to ``path`` (``.npz``: AMASS-style SMPL-X; ``.bvh``: BVH,
        ``up`` ``z`` or ``y``) through :func:`ssomotion.export.export_motion`; errors go to
        the status bar."""
        from ssomotion.export import export_format

        s = self.session
        track = s.motion
        if track is None:
            s.error("Export motion: load or synthesise a motion first")
            return False
        try:
            fmt = export_format(path, up)
        except SSOMotionError as e:
            s.error(f"Export motion: {e}")
            return False
        model = getattr(s.body, "model", None)  # the body model's rest skeleton (a stand-in has none)

        def job(progress, cancelled):
            from ssomotion.body.motion import Motion
            from ssomotion.export import export_motion

            progress(0.2, f"exporting {Path(path).name}")
            return export_motion(Motion(track.params, fps=track.fps), path, model, up=up)

        return self.run_job(f"export {Path(path).name}", job,
                            lambda out: s.info(f"exported {len(track)} frames ({fmt}{', ' + up + ' up' if fmt == 'bvh' else ''}) to {out}"))

    # ------------------------------------------------------------------ screenshots
    def grab_window(self) -> QImage:
        """The whole window as an image, the 3D view included.

        The VTK view is rendered first; if the window grab shows it black / uniform (some GL
        setups do not grab OpenGL widgets), the render window's own pixels are painted in.
        """
        from PySide6.QtWidgets import QApplication

        self.flush()
        self.view.set_antialiasing(True)
        try:
            self.plotter.render()
            QApplication.processEvents()
            img = self.grab().toImage().convertToFormat(QImage.Format.Format_RGB888)
        finally:
            self.view.set_antialiasing(not self._still_aa_only)
        origin = self.plotter.mapTo(self, QPoint(0, 0))
        r = img.devicePixelRatio()
        x0, y0 = int(origin.x() * r), int(origin.y() * r)
        w, h = int(self.plotter.width() * r), int(self.plotter.height() * r)
        area = qimage_to_array(img)[y0 : y0 + h, x0 : x0 + w]
        if area.size == 0 or area.std() < 1.0:
            shot = np.ascontiguousarray(self.plotter.screenshot(return_img=True, transparent_background=False)[..., :3])
            from viewer.widgets import to_qimage

            painter = QPainter(img)
            painter.drawImage(x0, y0, to_qimage(shot).scaled(w, h))
            painter.end()
            log.info("viewer: the window grab had a uniform 3D area; painted the VTK render into it")
        return img

    def save_screenshot(self, path: str | Path | None = None) -> Path | None:
        """Save the whole window as PNG (default: ``ssomotion-view-<time>.png`` here)."""
        path = Path(path) if path else Path.cwd() / f"ssomotion-view-{datetime.now():%Y%m%d-%H%M%S}.png"
        from ssomotion.io import atomic_path

        img = self.grab_window()
        try:
            with atomic_path(path, suffix=".png") as tmp:
                if not img.save(str(tmp), "PNG"):
                    raise OSError("Qt could not write the PNG")
        except OSError as e:
            self.session.error(f"screenshot {path}: {e}")
            return None
        self.session.info(f"screenshot saved to {path}")
        return path


def qimage_to_array(img: QImage) -> np.ndarray:
    """``QImage`` (any format) -> ``(H, W, 3) uint8``."""
    img = img.convertToFormat(QImage.Format.Format_RGB888)
    w, h, bpl = img.width(), img.height(), img.bytesPerLine()
    buf = np.frombuffer(img.constBits(), np.uint8, count=bpl * h).reshape(h, bpl)
    return buf[:, : 3 * w].reshape(h, w, 3).copy()
