"""Qt panels of the main window. Each panel reads a :class:`~viewer.session.Session` in
``refresh(session)`` and turns user input into session commands; no logic of its own."""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import QSize, Qt, Signal
from PySide6.QtGui import QColor, QFont, QImage, QPainter, QPixmap
from PySide6.QtWidgets import (
    QCheckBox,
    QComboBox,
    QDoubleSpinBox,
    QFormLayout,
    QGridLayout,
    QGroupBox,
    QHBoxLayout,
    QLabel,
    QLineEdit,
    QProgressBar,
    QPushButton,
    QSizePolicy,
    QSlider,
    QSpinBox,
    QStyle,
    QVBoxLayout,
    QWidget,
)

from ssomotion.occupancy.triplane import PLANES
from ssomotion.penetration import CHANNELS
from ssomotion.penetration.profile import CHANNEL_TITLES
from ssomotion.semantics.palette import label_palette
from ssomotion.semantics.vocab import GLOBAL
from viewer.maps import MAP_MODES, MODE_TITLES, PLANE_TITLES, depth_lut, is_model_plane, max_depth, pixel_info, plane_image
from viewer.session import LAYER_DEFAULTS, NEEDS_CHECKPOINT, Session

#: Screen pixels per map pixel.
MAP_SCALE = 2
LAYER_TITLES = {
    "scene": "scene mesh", "voxels": "SSO voxels", "sensor_box": "sensor grid box", "sensor_points": "sensor points (1/10)",
    "body": "body mesh", "skeleton": "skeleton", "penetration": "penetration (red)", "markers": "start / goal markers",
    "path": "planned path", "trajectory": "motion trajectory", "legend": "label legend",
}  # fmt: skip


def to_qimage(rgb: np.ndarray) -> QImage:
    """``(H, W, 3) uint8`` -> a ``QImage`` that owns its pixels."""
    rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
    h, w, _ = rgb.shape
    return QImage(rgb.data, w, h, 3 * w, QImage.Format.Format_RGB888).copy()


def _set_text(label: QLabel, text: str) -> None:
    """``label.setText(text)`` unless it shows ``text`` already (no relayout, no repaint)."""
    if label.text() != text:
        label.setText(text)


def _no_focus(*widgets: QWidget) -> None:
    for w in widgets:
        w.setFocusPolicy(Qt.FocusPolicy.NoFocus)


# =========================================================================== maps
class MapImage(QWidget):
    """A map image shown at an integer scale with nearest-neighbour pixels; reports the map
    pixel under the cursor.

    The image lives in one ``(H, W, 3) uint8`` buffer that a ``QImage`` wraps without a
    copy; :meth:`set_image` overwrites the buffer and schedules a repaint, which scales it
    while painting. Nothing is allocated per frame (no new ``QImage`` / ``QPixmap``)."""

    hovered = Signal(str, int, int)  # plane, row, col (-1, -1 when the cursor leaves)

    def __init__(self, plane: str, parent=None):
        super().__init__(parent)
        self.plane = plane
        self.setMouseTracking(True)
        self.setSizePolicy(QSizePolicy.Policy.Fixed, QSizePolicy.Policy.Fixed)
        self.setAttribute(Qt.WidgetAttribute.WA_OpaquePaintEvent)  # the image covers the widget
        self._buf: np.ndarray | None = None
        self._qimage: QImage | None = None
        self.updates = 0  # set_image calls (tests)

    def set_image(self, rgb: np.ndarray) -> None:
        """Show ``(H, W, 3) uint8`` ``rgb`` (copied into the widget's buffer)."""
        h, w, _ = rgb.shape
        if self._buf is None or self._buf.shape != (h, w, 3):
            self._buf = np.zeros((h, w, 3), np.uint8)
            self._qimage = QImage(self._buf.data, w, h, 3 * w, QImage.Format.Format_RGB888)
            self.setFixedSize(w * MAP_SCALE, h * MAP_SCALE)
        np.copyto(self._buf, rgb, casting="unsafe")
        self.updates += 1
        self.update()

    def array(self) -> np.ndarray | None:
        """A copy of the map image shown, ``(H, W, 3) uint8`` at map resolution (None before the first)."""
        return None if self._buf is None else self._buf.copy()

    def pixmap(self) -> QPixmap:
        """The image as shown (scaled), a null pixmap before the first image."""
        if self._qimage is None:
            return QPixmap()
        return QPixmap.fromImage(self._qimage).scaled(self.width(), self.height(), Qt.AspectRatioMode.IgnoreAspectRatio,
                                                      Qt.TransformationMode.FastTransformation)

    def sizeHint(self) -> QSize:
        return self.size() if self._buf is not None else QSize(101 * MAP_SCALE, 81 * MAP_SCALE)

    def paintEvent(self, ev) -> None:
        if self._qimage is None:
            return
        p = QPainter(self)
        p.setRenderHint(QPainter.RenderHint.SmoothPixmapTransform, False)  # nearest neighbour
        p.drawImage(self.rect(), self._qimage)
        p.end()

    def mouseMoveEvent(self, ev) -> None:
        p = ev.position()
        self.hovered.emit(self.plane, int(p.y()) // MAP_SCALE, int(p.x()) // MAP_SCALE)
        super().mouseMoveEvent(ev)

    def leaveEvent(self, ev) -> None:
        self.hovered.emit(self.plane, -1, -1)
        super().leaveEvent(ev)


class MapPanel(QWidget):
    """One plane: title, RGB / depth / semantic switch, image."""

    mode_changed = Signal(str, str)  # plane, mode

    def __init__(self, plane: str, parent=None):
        super().__init__(parent)
        self.plane = plane
        title = PLANE_TITLES[plane]
        self.title = QLabel(title if is_model_plane(plane) else title.replace(" (", "\n("))
        f = QFont(self.title.font())
        f.setBold(is_model_plane(plane))
        f.setItalic(not is_model_plane(plane))
        self.title.setFont(f)
        if not is_model_plane(plane):
            self.title.setStyleSheet("color: #8a5a00;")
            self.title.setToolTip("computed and shown, but not fed to the model (as in the paper)")
        self.mode = QComboBox()
        for m in MAP_MODES:
            self.mode.addItem(MODE_TITLES[m], m)
        self.mode.currentIndexChanged.connect(lambda _i: self.mode_changed.emit(self.plane, self.mode.currentData()))
        _no_focus(self.mode)
        self.image = MapImage(plane)
        self._shown: tuple | None = None  # (maps, mode) on screen
        head = QHBoxLayout()
        head.addWidget(self.title, 1)
        head.addWidget(self.mode)
        lay = QVBoxLayout(self)
        lay.setContentsMargins(2, 2, 2, 2)
        lay.setSpacing(2)
        lay.addLayout(head)
        lay.addWidget(self.image, 0, Qt.AlignmentFlag.AlignHCenter | Qt.AlignmentFlag.AlignTop)

    def refresh(self, session: Session) -> None:
        mode = session.map_modes[self.plane]
        if self.mode.currentData() != mode:
            self.mode.blockSignals(True)
            self.mode.setCurrentIndex(MAP_MODES.index(mode))
            self.mode.blockSignals(False)
        maps = session.maps
        if maps is not None and (self._shown is None or self._shown[0] is not maps or self._shown[1] != mode):
            self._shown = (maps, mode)
            self.image.set_image(plane_image(maps[self.plane], mode, max_depth(maps)))


class MapsPanel(QWidget):
    """The six tri-plane maps of the current body frame, live, with a hover read-out."""

    def __init__(self, session: Session, parent=None):
        super().__init__(parent)
        self.session = session
        self.panels = {p: MapPanel(p) for p in PLANES}
        grid = QGridLayout()
        grid.setSpacing(4)
        for i, p in enumerate(PLANES):
            grid.addWidget(self.panels[p], i // 2, i % 2, Qt.AlignmentFlag.AlignTop)
            self.panels[p].mode_changed.connect(session.set_map_mode)
            self.panels[p].image.hovered.connect(self._hover)
        self.all_modes = QComboBox()
        self.all_modes.addItem("set all…", "")
        for m in MAP_MODES:
            self.all_modes.addItem(f"all {MODE_TITLES[m]}", m)
        self.all_modes.activated.connect(self._set_all)
        _no_focus(self.all_modes)
        self.frame_label = QLabel()
        self.readout = QLabel("hover a map for its label and depth")
        self.readout.setWordWrap(True)
        self.readout.setMinimumHeight(34)
        self.readout.setStyleSheet("background: #eef1f5; border: 1px solid #c9ced6; padding: 3px;")
        top = QHBoxLayout()
        top.addWidget(self.frame_label, 1)
        top.addWidget(self.all_modes)
        lay = QVBoxLayout(self)
        lay.setContentsMargins(4, 4, 4, 4)
        lay.addLayout(top)
        lay.addLayout(grid)
        lay.addWidget(self.readout)
        self.depth_key = QWidget()
        self.depth_bar = QLabel()
        self.depth_max = QLabel()
        row = QHBoxLayout(self.depth_key)
        row.setContentsMargins(0, 0, 0, 0)
        row.addWidget(QLabel("depth 0 m"))
        row.addWidget(self.depth_bar)
        row.addWidget(self.depth_max, 1)
        self.depth_key.setToolTip("depth colour map (near = bright); dark grey = nothing within the grid")
        self.label_key = QLabel()
        self._label_ids: tuple[int, ...] | None = None
        self.label_key.setWordWrap(True)
        self.label_key.setTextFormat(Qt.TextFormat.RichText)
        lay.addWidget(self.depth_key)
        lay.addWidget(self.label_key)
        lay.addStretch(1)

    def _refresh_keys(self, session: Session, maps) -> None:
        """Depth colour key and label chips, under the panels; the widgets are only touched
        when what they show changes (not every frame)."""
        modes = set(session.map_modes.values())
        if "depth" in modes:
            if self.depth_bar.pixmap().isNull():
                bar = np.repeat(depth_lut()[None], 12, axis=0)
                self.depth_bar.setPixmap(QPixmap.fromImage(to_qimage(bar)).scaled(180, 12))
            _set_text(self.depth_max, f"{max_depth(maps):.2f} m · dark grey: empty")
        self.depth_key.setVisible("depth" in modes)
        if "semantic" in modes:
            ids = tuple(sorted(set(np.unique(np.concatenate([maps[p].label.ravel() for p in PLANES])).tolist()) - {0}))
            if ids != self._label_ids:
                self._label_ids = ids
                pal = label_palette()
                chips = [f'<span style="background-color: rgb({pal[i][0]},{pal[i][1]},{pal[i][2]});">&nbsp;&nbsp;&nbsp;'
                         f"</span>&nbsp;{GLOBAL.names[i]}" for i in ids]
                self.label_key.setText("labels: " + " &nbsp; ".join(chips) if chips else "labels: none")
        self.label_key.setVisible("semantic" in modes)

    def _set_all(self, index: int) -> None:
        mode = self.all_modes.itemData(index)
        if mode:
            self.session.set_map_mode("all", mode)
        self.all_modes.setCurrentIndex(0)

    def _hover(self, plane: str, row: int, col: int) -> None:
        maps = self.session.maps
        info = pixel_info(maps, plane, row, col) if maps is not None and row >= 0 else None
        self.readout.setText(info.describe() if info else "hover a map for its label and depth")
        self.panels[plane].image.setToolTip(info.describe() if info else "")

    def refresh(self, session: Session) -> None:
        maps = session.maps
        if maps is not None:
            f = maps.frame
            _set_text(self.frame_label, f"pelvis ({f.pelvis[0]:.2f}, {f.pelvis[1]:.2f}, {f.pelvis[2]:.2f}) m · "
                                        f"heading {f.heading_deg:.0f}°")
        for p in self.panels.values():
            p.refresh(session)
        if maps is not None:
            self._refresh_keys(session, maps)


# =========================================================================== controls
class ControlsPanel(QWidget):
    """Scene, display, layers, start pose, goal / task / instruction, synthesis buttons."""

    open_scene = Signal()
    open_motion = Signal()
    synthesize = Signal()
    synthesize_to_end = Signal()
    step_round = Signal()
    step_denoise = Signal()
    open_second = Signal()
    synthesize_second = Signal()
    clear_second = Signal()

    def __init__(self, session: Session, parent=None):
        super().__init__(parent)
        self.session = session
        lay = QVBoxLayout(self)
        lay.setContentsMargins(4, 4, 4, 4)

        # scene
        box = QGroupBox("Scene")
        form = QFormLayout(box)
        self.scene_label = QLabel("-")
        self.scene_label.setWordWrap(True)
        self.colors = QComboBox()
        self.colors.addItem("vertex colours", "rgb")
        self.colors.addItem("semantic labels", "semantic")
        self.colors.currentIndexChanged.connect(lambda _i: session.set_scene_colors(self.colors.currentData()))
        self.walls = QComboBox()
        for text, mode in (("cut away (camera side)", "cutaway"), ("solid", "solid"), ("hidden", "hidden")):
            self.walls.addItem(text, mode)
        self.walls.currentIndexChanged.connect(lambda _i: session.set_walls(self.walls.currentData()))
        open_btn = QPushButton("Open scene…")
        open_btn.clicked.connect(self.open_scene)
        form.addRow(self.scene_label)
        form.addRow("colours", self.colors)
        form.addRow("walls", self.walls)
        form.addRow(open_btn)
        lay.addWidget(box)

        # layers
        box = QGroupBox("Layers")
        grid = QGridLayout(box)
        grid.setVerticalSpacing(1)
        self.layer_boxes: dict[str, QCheckBox] = {}
        for i, name in enumerate(LAYER_DEFAULTS):
            cb = QCheckBox(LAYER_TITLES.get(name, name))
            cb.toggled.connect(lambda on, n=name: session.set_layer(n, on))
            grid.addWidget(cb, i // 2, i % 2)
            self.layer_boxes[name] = cb
        lay.addWidget(box)

        # start pose
        box = QGroupBox("Start pose")
        form = QFormLayout(box)
        self.sx, self.sy, self.sh = (self._spin(-100, 100, 0.05, " m"), self._spin(-100, 100, 0.05, " m"),
                                     self._spin(-180, 180, 5.0, "°", wrap=True))
        self.sx.valueChanged.connect(lambda v: session.set_start(x=v))
        self.sy.valueChanged.connect(lambda v: session.set_start(y=v))
        self.sh.valueChanged.connect(lambda v: session.set_start(heading_deg=v))
        form.addRow("x", self.sx)
        form.addRow("y", self.sy)
        form.addRow("heading", self.sh)
        hint = QLabel("Shift+click floor: move · Shift+drag: turn · Shift+←/→: turn 5°")
        hint.setWordWrap(True)
        hint.setStyleSheet("color: #5c6370;")
        form.addRow(hint)
        lay.addWidget(box)

        # goal and task
        box = QGroupBox("Goal and task")
        form = QFormLayout(box)
        self.goal_label = QLabel("click the floor")
        self.task_label = QLabel("click a piece of furniture")
        self.task_label.setWordWrap(True)
        self.instruction = QLineEdit()
        self.instruction.setPlaceholderText("instruction, e.g. walk to the bed and lie down")
        self.instruction.editingFinished.connect(lambda: session.set_instruction(self.instruction.text()))
        clear = QPushButton("Clear goal and task")
        clear.clicked.connect(session.clear_goal)
        form.addRow("walk goal", self.goal_label)
        form.addRow("task", self.task_label)
        form.addRow(self.instruction)
        form.addRow(clear)
        lay.addWidget(box)

        # synthesis / motion
        box = QGroupBox("Motion")
        v = QVBoxLayout(box)
        row = QHBoxLayout()
        self.synth_btn = QPushButton("Synthesize")
        self.round_btn = QPushButton("Step round (N)")
        self.denoise_btn = QPushButton("Step denoise (D)")
        self.synth_btn.clicked.connect(self.synthesize)
        self.round_btn.clicked.connect(self.step_round)
        self.denoise_btn.clicked.connect(self.step_denoise)
        for b in (self.synth_btn, self.round_btn, self.denoise_btn):
            row.addWidget(b)
        v.addLayout(row)
        self.to_end_btn = QPushButton("Synthesize to the end (Shift+N)")
        self.to_end_btn.clicked.connect(self.synthesize_to_end)
        v.addWidget(self.to_end_btn)
        motion_btn = QPushButton("Open motion…")
        motion_btn.clicked.connect(self.open_motion)
        v.addWidget(motion_btn)
        # A/B comparison (viewer.compare)
        self.second_label = QLabel("B: none")
        self.second_label.setWordWrap(True)
        self.second_btn = QPushButton("Open second motion…")
        self.second_btn.setToolTip("show another motion in this scene as a translucent ghost, frame-synced")
        self.second_btn.clicked.connect(self.open_second)
        self.again_btn = QPushButton("Synthesize again with another seed")
        self.again_btn.setToolTip("roll out the same start / goal / task with the next seed into slot B")
        self.again_btn.clicked.connect(self.synthesize_second)
        self.clear_second_btn = QPushButton("Clear B")
        self.clear_second_btn.clicked.connect(self.clear_second)
        row = QHBoxLayout()
        row.addWidget(self.second_btn, 1)
        row.addWidget(self.clear_second_btn)
        v.addWidget(self.second_label)
        v.addLayout(row)
        v.addWidget(self.again_btn)
        self.body_label = QLabel("body: loading…")
        self.body_label.setWordWrap(True)
        v.addWidget(self.body_label)
        lay.addWidget(box)
        lay.addStretch(1)
        _no_focus(open_btn, clear, motion_btn, self.synth_btn, self.round_btn, self.denoise_btn, self.colors, self.walls,
                  self.to_end_btn, self.second_btn, self.again_btn, self.clear_second_btn, *self.layer_boxes.values())

    @staticmethod
    def _spin(lo: float, hi: float, step: float, suffix: str, wrap: bool = False) -> QDoubleSpinBox:
        s = QDoubleSpinBox()
        s.setRange(lo, hi)
        s.setSingleStep(step)
        s.setDecimals(2 if suffix.strip() == "m" else 0)
        s.setSuffix(suffix)
        s.setWrapping(wrap)
        s.setKeyboardTracking(False)
        return s

    def refresh(self, session: Session) -> None:
        p = session.prepared
        if p is not None:
            src = str(p.source) if p.source else "built-in demo room"
            extra = f"<br><i>preview of {p.mesh.decimated_from:,} faces</i>" if p.mesh is not None and p.mesh.decimated_from else ""
            _set_text(self.scene_label, f"<b>{p.name}</b><br>{src}{extra}")
        for combo, value in ((self.colors, session.scene_colors), (self.walls, session.walls)):
            i = combo.findData(value)
            if combo.currentIndex() != i:
                combo.blockSignals(True)
                combo.setCurrentIndex(i)
                combo.blockSignals(False)
        for name, cb in self.layer_boxes.items():
            if cb.isChecked() != session.layers[name]:
                cb.blockSignals(True)
                cb.setChecked(session.layers[name])
                cb.blockSignals(False)
        s = session.start
        for spin, value in ((self.sx, s.x), (self.sy, s.y), (self.sh, s.heading_deg)):
            if abs(spin.value() - value) > 1e-6:
                spin.blockSignals(True)
                spin.setValue(value)
                spin.blockSignals(False)
        g = session.goal
        _set_text(self.goal_label, "click the floor" if g is None else f"({g[0]:.2f}, {g[1]:.2f}) m")
        _set_text(self.task_label, "click a piece of furniture" if session.task is None else session.task.describe())
        if self.instruction.text() != session.instruction and not self.instruction.hasFocus():
            self.instruction.setText(session.instruction)
        can = session.can_synthesize
        tip = "" if can else (session.rollout_unavailable or NEEDS_CHECKPOINT)
        running = session.rollout is not None and not session.rollout.finished
        for b in (self.synth_btn,):
            b.setEnabled(can)
            b.setToolTip(tip or "start a rollout from the start pose toward the goal / task / instruction")
        self.to_end_btn.setEnabled(can)
        self.to_end_btn.setToolTip(tip or "run every remaining round (a new rollout when none runs); Cancel stops it")
        self.again_btn.setEnabled(can)
        for b in (self.round_btn, self.denoise_btn):
            b.setEnabled(can and running)
            b.setToolTip(tip or ("" if running else "press Synthesize first"))
        if session.body_loaded:
            _set_text(self.body_label, f"body: {session.body.describe()}")
            style = "color: #b5179e;" if session.body.is_standin else ""
            if self.body_label.styleSheet() != style:
                self.body_label.setStyleSheet(style)


# =========================================================================== timeline
class TimelinePanel(QWidget):
    """Play / pause, step, scrub, fps, loop; progress and Cancel of background work."""

    cancel = Signal()

    def __init__(self, session: Session, parent=None):
        super().__init__(parent)
        self.session = session
        icon = self.style().standardIcon
        sp = QStyle.StandardPixmap
        self._play_icon, self._pause_icon = icon(sp.SP_MediaPlay), icon(sp.SP_MediaPause)
        self.reset_btn = QPushButton(icon(sp.SP_MediaSkipBackward), "")
        self.back_btn = QPushButton(icon(sp.SP_MediaSeekBackward), "")
        self.play_btn = QPushButton(self._play_icon, "Play")
        self.fwd_btn = QPushButton(icon(sp.SP_MediaSeekForward), "")
        self.reset_btn.setToolTip("reset (R)")
        self.back_btn.setToolTip("previous frame (←)")
        self.play_btn.setToolTip("play / pause (Space)")
        self.fwd_btn.setToolTip("next frame (→)")
        self.reset_btn.clicked.connect(session.reset)
        self.back_btn.clicked.connect(lambda: session.step(-1))
        self.fwd_btn.clicked.connect(lambda: session.step(1))
        self.play_btn.clicked.connect(session.toggle_play)
        self.slider = QSlider(Qt.Orientation.Horizontal)
        self.slider.setRange(0, 0)
        self.slider.valueChanged.connect(session.seek)
        self.frame_label = QLabel("no motion")
        self.frame_label.setMinimumWidth(150)
        self.fps = QSpinBox()
        self.fps.setRange(1, 240)
        self.fps.setSuffix(" fps")
        self.fps.setKeyboardTracking(False)
        self.fps.valueChanged.connect(lambda v: session.set_fps(float(v)))
        self.loop = QCheckBox("loop")
        self.loop.toggled.connect(session.set_loop)
        self.progress = QProgressBar()
        self.progress.setRange(0, 1000)
        self.progress.setTextVisible(True)
        self.progress.setFixedWidth(260)
        self.progress.setFormat("idle")
        self.progress.setValue(0)
        self.cancel_btn = QPushButton("Cancel")
        self.cancel_btn.setEnabled(False)
        self.cancel_btn.clicked.connect(self.cancel)
        _no_focus(self.reset_btn, self.back_btn, self.play_btn, self.fwd_btn, self.slider, self.fps, self.loop, self.cancel_btn)
        for b in (self.reset_btn, self.back_btn, self.fwd_btn):
            b.setFixedWidth(38)
        self.play_btn.setFixedWidth(84)
        lay = QHBoxLayout(self)
        lay.setContentsMargins(6, 2, 6, 2)
        for w in (self.reset_btn, self.back_btn, self.play_btn, self.fwd_btn):
            lay.addWidget(w)
        lay.addWidget(self.slider, 1)
        lay.addWidget(self.frame_label)
        lay.addWidget(self.fps)
        lay.addWidget(self.loop)
        lay.addSpacing(12)
        lay.addWidget(self.progress)
        lay.addWidget(self.cancel_btn)

    def sizeHint(self) -> QSize:
        return QSize(900, 40)

    def refresh(self, session: Session) -> None:
        n = session.num_frames
        for w in (self.slider, self.fps, self.loop):
            w.blockSignals(True)
        self.slider.setRange(0, max(0, n - 1))
        self.slider.setValue(session.frame_index if session.showing == "motion" else 0)
        self.slider.setEnabled(n > 0)
        self.fps.setValue(int(round(session.playback_fps)))
        self.loop.setChecked(session.loop)
        for w in (self.slider, self.fps, self.loop):
            w.blockSignals(False)
        for b in (self.back_btn, self.fwd_btn, self.play_btn):
            b.setEnabled(n > 0)
        if self.play_btn.text() != ("Pause" if session.playing else "Play"):
            self.play_btn.setText("Pause" if session.playing else "Play")
            self.play_btn.setIcon(self._pause_icon if session.playing else self._play_icon)
        if n == 0:
            _set_text(self.frame_label, "no motion (--motion)")
        elif session.showing == "motion":
            _set_text(self.frame_label, f"frame {session.frame_index + 1} / {n}")
        else:
            _set_text(self.frame_label, f"start pose · {n} frames")

    def set_busy(self, text: str | None, fraction: float = 0.0) -> None:
        if text is None:
            self.progress.setValue(0)
            self.progress.setFormat("idle")
            self.cancel_btn.setEnabled(False)
        else:
            self.progress.setValue(int(1000 * fraction))
            self.progress.setFormat(text[:40])
            self.cancel_btn.setEnabled(True)


# =========================================================================== penetration
#: Bar colours of the penetration plot per channel: (bars, the channel's worst frame).
CHANNEL_COLORS = {"objects": ((225, 30, 30), (130, 0, 0)), "floor": ((40, 100, 210), (10, 35, 120))}
#: Button text of each channel's worst frame.
WORST_BUTTONS = {"objects": "Worst furniture frame", "floor": "Worst floor frame"}


def channel_bars(depth: np.ndarray, count: np.ndarray, columns: np.ndarray, top: float, height: int) -> np.ndarray:
    """``(W,) int64`` bar heights in pixels of one channel over ``columns (W,)`` (the frame
    of each pixel column): ``depth (T,)`` metres scaled so that ``top`` metres fill
    ``height`` pixels; a penetrating frame (``count (T,) > 0``) gets at least 2 pixels, a
    frame within the tolerance none."""
    d = np.where(count > 0, depth, 0.0)[columns]
    bar = np.round(d / top * height).astype(np.int64) if top > 0 else np.zeros(len(columns), np.int64)
    bar[(count[columns] > 0) & (bar < 2)] = 2
    return np.minimum(bar, height)


class PenetrationPlot(QWidget):
    """The deepest vertex of each frame of the motion, one lane per channel (furniture on
    top in red, the floor below in blue; one depth scale for both, the channel's worst frame
    darker), the frame shown now as a line; a click seeks to the frame under the pointer."""

    seek = Signal(int)
    lane_gap = 3

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setMinimumHeight(64)
        self.setSizePolicy(QSizePolicy.Policy.Expanding, QSizePolicy.Policy.Fixed)
        self.setCursor(Qt.CursorShape.PointingHandCursor)
        self.profile = None
        self.current = -1
        self._img: QImage | None = None
        self._img_key: tuple | None = None

    def set_state(self, profile, current: int) -> None:
        if profile is not self.profile:
            self.profile, self._img_key = profile, None
            self.update()
        if current != self.current:
            self.current = int(current)
            self.update()

    def frame_at(self, x: float) -> int:
        """The frame drawn in the pixel column under ``x`` (widget pixels), -1 without a profile."""
        n = len(self.profile) if self.profile is not None else 0
        return int(self._columns(np.array([int(np.floor(x))]), n)[0]) if n else -1

    def _columns(self, x: np.ndarray, n: int) -> np.ndarray:
        """``(W,) int64`` the frame (of ``n``) drawn in each pixel column ``x (W,)``: the one
        under the column's centre."""
        return np.clip((x + 0.5) / max(self.width(), 1) * n, 0, n - 1).astype(np.int64)

    def x_of(self, frame: int) -> int:
        n = len(self.profile) if self.profile is not None else 0
        return int((frame + 0.5) / max(n, 1) * self.width())

    def lane(self, name: str) -> tuple[int, int]:
        """Rows ``[y0, y1)`` of channel ``name``'s lane (``"objects"`` above ``"floor"``)."""
        h = max(self.height(), 1)
        half = (h - self.lane_gap) // 2
        return (0, half) if name == CHANNELS[0] else (h - half, h)

    def _bars(self) -> QImage:
        """The two lanes' bars as an image of the widget's size (rebuilt on a new profile or size)."""
        w, h = max(self.width(), 1), max(self.height(), 1)
        key = (id(self.profile), w, h)
        if self._img_key != key:
            img = np.full((h, w, 3), 246, np.uint8)
            p = self.profile
            if p is not None and len(p):
                col = self._columns(np.arange(w), len(p))
                top = max(p.objects.max_depth, p.floor.max_depth)
                for name in CHANNELS:
                    self._paint_lane(img, p.channel(name), col, top)
            self._buf = np.ascontiguousarray(img)
            self._img = QImage(self._buf.data, w, h, 3 * w, QImage.Format.Format_RGB888)
            self._img_key = key
        return self._img

    def _paint_lane(self, img: np.ndarray, chan, col: np.ndarray, top: float) -> None:
        """Draw ``chan``'s bars into its lane of ``img (H, W, 3)``, bottom up."""
        y0, y1 = self.lane(chan.name)
        bar = channel_bars(chan.depth, chan.count, col, top, y1 - y0 - 2)
        on = np.arange(y1 - y0)[:, None] >= (y1 - y0 - bar)[None, :]
        lane = img[y0:y1]
        color, worst_color = CHANNEL_COLORS[chan.name]
        lane[on] = color
        lane[on & (col == chan.worst)[None, :]] = worst_color

    def _lane_texts(self, painter: QPainter) -> None:
        """Each lane's name (and the no-floor note)."""
        p = self.profile
        font = painter.font()
        font.setPointSizeF(max(font.pointSizeF() - 1.5, 6.0))
        painter.setFont(font)
        painter.setPen(QColor("#555b66"))
        for name in CHANNELS:
            y0, _ = self.lane(name)
            text = CHANNEL_TITLES[name] + (f" ({p.note})" if name == "floor" and p is not None and p.note else "")
            painter.drawText(4, y0 + painter.fontMetrics().ascent() + 1, text)

    def paintEvent(self, ev) -> None:
        painter = QPainter(self)
        painter.drawImage(0, 0, self._bars())
        self._lane_texts(painter)
        if self.profile is not None and 0 <= self.current < len(self.profile):
            painter.setPen(QColor("#1d3557"))
            x = self.x_of(self.current)
            painter.drawLine(x, 0, x, self.height())
        painter.setPen(QColor("#c9ced6"))
        painter.drawRect(0, 0, self.width() - 1, self.height() - 1)
        y = self.lane(CHANNELS[1])[0] - self.lane_gap // 2 - 1
        painter.drawLine(0, y, self.width(), y)
        painter.end()

    def mousePressEvent(self, ev) -> None:
        i = self.frame_at(ev.position().x())
        if i >= 0:
            self.seek.emit(i)


def title_line(profile) -> str:
    """The panel's title: how depth is measured, the tolerance and the plot's depth scale
    (``"Penetration (mesh distance, deeper than 1 cm; full bar 30.0 cm)"``)."""
    top = max(profile.objects.max_depth, profile.floor.max_depth)
    scale = f"; full bar {100 * top:.1f} cm" if top > profile.tolerance else ""
    return f"<b>Penetration</b> ({profile.kind}, deeper than {100 * profile.tolerance:.0f} cm{scale})"


def channel_line(profile, name: str) -> str:
    """One read-out line of channel ``name``: its worst frame and how many frames penetrate
    (``"floor: frame 21, 152 vertices 30.0 cm deep · 1/31 frames"``), or the profile's note
    for a floor that was not found."""
    if name == "floor" and profile.note:
        return f"{CHANNEL_TITLES[name]}: {profile.note}"
    chan = profile.channel(name)
    return f"{chan.describe()} · {chan.penetrating_frames}/{len(profile)} frames"


def now_line(profile, index: int) -> str:
    """The read-out line of frame ``index``: each measured channel
    (``"now: furniture: frame 3 clean; floor: frame 3, 152 vertices 30.0 cm deep"``; the
    floor left out when the profile's note says it is off)."""
    names = [n for n in CHANNELS if not (n == "floor" and profile.note)]
    return "now: " + "; ".join(profile.channel(name).describe(index) for name in names)


class PenetrationPanel(QWidget):
    """Per-frame penetration of the loaded motion into the scene, the furniture and the floor
    apart: the plot, one read-out line per channel with a button to its worst frame, the
    frame shown now, and a button to the worst frame of either."""

    def __init__(self, session: Session, parent=None):
        super().__init__(parent)
        self.session = session
        self.title = QLabel("<b>Penetration</b>")
        self.plot = PenetrationPlot()
        self.plot.seek.connect(session.seek)
        self.channel_labels = {name: QLabel("") for name in CHANNELS}
        self.channel_btns = {name: QPushButton(WORST_BUTTONS[name]) for name in CHANNELS}
        for name, btn in self.channel_btns.items():
            btn.clicked.connect(lambda _=False, n=name: session.seek_worst_penetration(n))
        self.current_label = QLabel("")
        self.worst_btn = QPushButton("Worst frame")
        self.worst_btn.setToolTip("the deepest vertex of the motion, furniture or floor")
        self.worst_btn.clicked.connect(lambda: session.seek_worst_penetration())
        _no_focus(self.worst_btn, *self.channel_btns.values())
        grid = QGridLayout()
        grid.setContentsMargins(0, 0, 0, 0)
        grid.setVerticalSpacing(0)
        grid.addWidget(self.title, 0, 0)
        grid.addWidget(self.worst_btn, 0, 1)
        for row, name in enumerate(CHANNELS, start=1):
            self.channel_labels[name].setMinimumWidth(330)
            grid.addWidget(self.channel_labels[name], row, 0)
            grid.addWidget(self.channel_btns[name], row, 1)
        grid.addWidget(self.current_label, len(CHANNELS) + 1, 0, 1, 2)
        # slot B of an A/B comparison (viewer.compare): its plot beside the first
        self.second_plot = PenetrationPlot()
        self.second_plot.seek.connect(session.seek)
        self.second_title = QLabel("")
        # one line that never widens the window (at 1280 px it is cut at the box's edge;
        # the tool tip has all of it), so loading B changes neither the window nor the 3D view
        self.second_title.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Preferred)
        self.second_box = QWidget()
        col = QVBoxLayout(self.second_box)
        col.setContentsMargins(0, 0, 0, 0)
        col.setSpacing(0)
        col.addWidget(self.second_title)
        col.addWidget(self.second_plot)
        self.second_box.setVisible(False)
        lay = QHBoxLayout(self)
        lay.setContentsMargins(6, 0, 6, 2)
        lay.addLayout(grid)
        lay.addWidget(self.plot, 1)
        lay.addWidget(self.second_box, 1)

    def refresh_second(self, profile, current: int, label: str) -> None:
        """Slot B's plot beside the first (hidden without a second motion's profile)."""
        self.second_box.setVisible(profile is not None)
        if profile is None:
            return
        self.second_plot.set_state(profile, current)
        text = f"<b>B</b> {label}: " + " · ".join(
            channel_line(profile, name) for name in CHANNELS if not (name == "floor" and profile.note))
        if text != self.second_title.text():
            self.second_title.setText(text)
            self.second_title.setToolTip(text)

    def refresh(self, session: Session) -> None:
        running = session.rollout is not None and not session.rollout.finished
        profile = None if running or session.motion is None else session.penetration
        self.plot.set_state(profile, session.frame_index if session.showing == "motion" else -1)
        if profile is None:
            self._show_empty("synthesising: computed when it finishes" if running else "no motion")
            return
        _set_text(self.title, title_line(profile))
        for name in CHANNELS:
            _set_text(self.channel_labels[name], channel_line(profile, name))
            self.channel_btns[name].setEnabled(profile.channel(name).worst >= 0)
        _set_text(self.current_label, now_line(profile, session.frame_index) if session.showing == "motion" else "")
        self.worst_btn.setEnabled(profile.worst >= 0)

    def _show_empty(self, text: str) -> None:
        _set_text(self.title, "<b>Penetration</b>")
        _set_text(self.channel_labels[CHANNELS[0]], text)
        for name in CHANNELS[1:]:
            _set_text(self.channel_labels[name], "")
        _set_text(self.current_label, "")
        for btn in (self.worst_btn, *self.channel_btns.values()):
            btn.setEnabled(False)


def status_color(is_error: bool) -> QColor:
    return QColor("#c1121f") if is_error else QColor("#222222")
