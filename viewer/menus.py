"""The main window's menu bar: File (open, export, record, screenshot), Synthesis and View
(docks, follow camera, default layout). Each action calls one window method; the keys stay
the window's shortcuts (menus only show them)."""

from __future__ import annotations

from PySide6.QtGui import QAction


def _action(win, menu, text: str, slot, shortcut_hint: str = "", checkable: bool = False) -> QAction:
    act = QAction(text + (f"\t{shortcut_hint}" if shortcut_hint else ""), win)
    act.setCheckable(checkable)
    act.triggered.connect(lambda _=False: slot())
    menu.addAction(act)
    return act


def build_menus(win) -> None:
    """Fill ``win.menuBar()``; the actions are kept as ``win.<name>_action`` for tests."""
    bar = win.menuBar()
    file = bar.addMenu("&File")
    _action(win, file, "Open scene…", win.ask_open_scene)
    _action(win, file, "Open motion…", win.ask_open_motion)
    win.open_second_action = _action(win, file, "Open second motion…", win.ask_open_second)
    file.addSeparator()
    win.export_action = _action(win, file, "Export motion…", win.ask_export_motion)
    win.record_action = _action(win, file, "Record video…", win.ask_record_video)
    _action(win, file, "Save screenshot", win.save_screenshot, "P")

    synth = bar.addMenu("&Synthesis")
    _action(win, synth, "Synthesize", win.synthesize)
    _action(win, synth, "Step round", win.step_round, "N")
    _action(win, synth, "Step denoise", win.step_denoise, "D")
    win.to_end_action = _action(win, synth, "Synthesize to the end", win.synthesize_to_end, "Shift+N")
    win.again_action = _action(win, synth, "Synthesize again with another seed", win.synthesize_second)
    _action(win, synth, "Clear second motion", win.compare.clear)

    view = bar.addMenu("&View")
    for dock in (win.controls_dock, win.maps_dock):
        view.addAction(dock.toggleViewAction())
    view.addSeparator()
    win.follow_action = _action(win, view, "Follow camera", win.toggle_follow, "F", checkable=True)
    _action(win, view, "Reset camera", win.reset, "R")
    win.default_layout_action = _action(win, view, "Default layout", win.default_layout)
