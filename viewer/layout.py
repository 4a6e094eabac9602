"""Dock layout of the main window: a default that fits a laptop screen, and the user's
layout remembered between runs in a small JSON file.

* :func:`apply_default_layout` - the controls on the left and the tri-plane maps on the
  right when both fit beside a 3D view of at least :data:`MIN_VIEW_SHARE` of the window
  width; otherwise (a 1280 x 800 laptop) the two side docks are tabbed in one column on
  the right, sized to their content.
* :class:`LayoutStore` - ``QMainWindow.saveState`` / ``saveGeometry`` as base64 in JSON, at
  ``$SSOMOTION_VIEWER_LAYOUT`` if set, else ``$XDG_CONFIG_HOME/ssomotion/viewer-layout.json``
  (``~/.config/...``). The window only uses a store when given one (``ssomotion view`` does;
  tests give one under a temporary folder, the bench and ``--screenshot`` none).
"""

from __future__ import annotations

import base64
import json
import logging
import os
from dataclasses import dataclass
from pathlib import Path

from PySide6.QtCore import QByteArray, Qt, QTimer
from PySide6.QtWidgets import QDockWidget, QMainWindow

from ssomotion.io import atomic_path

log = logging.getLogger(__name__)

#: The 3D view's least share of the window width in the default layout.
MIN_VIEW_SHARE = 0.55
#: Environment variable naming the layout file.
ENV_LAYOUT = "SSOMOTION_VIEWER_LAYOUT"
#: Bumped when the docks change, so an old saved state is not applied to new docks.
LAYOUT_VERSION = 1


def default_layout_path() -> Path:
    """``$SSOMOTION_VIEWER_LAYOUT``, else ``$XDG_CONFIG_HOME/ssomotion/viewer-layout.json``
    (``XDG_CONFIG_HOME`` defaults to ``~/.config``)."""
    env = os.environ.get(ENV_LAYOUT, "").strip()
    if env:
        return Path(env).expanduser()
    base = os.environ.get("XDG_CONFIG_HOME", "").strip() or str(Path.home() / ".config")
    return Path(base) / "ssomotion" / "viewer-layout.json"


def dock_width(dock: QDockWidget) -> int:
    """Pixels the dock needs across: its content's minimum width (scroll areas set it)."""
    w = dock.widget()
    return max(w.minimumWidth(), w.minimumSizeHint().width()) + 8


def apply_default_layout(win: QMainWindow, left: QDockWidget, right: QDockWidget) -> bool:
    """Place the side docks ``left`` (controls) and ``right`` (maps) for ``win``'s width;
    returns True when they were tabbed (``left`` raised: its controls come first)."""
    for d in (left, right):
        d.setFloating(False)
        d.setVisible(True)
    need = dock_width(left) + dock_width(right)
    tab = win.width() - need < MIN_VIEW_SHARE * win.width()
    win.removeDockWidget(left)
    win.removeDockWidget(right)
    if tab:
        win.addDockWidget(Qt.DockWidgetArea.RightDockWidgetArea, left)
        win.addDockWidget(Qt.DockWidgetArea.RightDockWidgetArea, right)
        win.tabifyDockWidget(left, right)  # tabs: controls, maps
        left.show()
        right.show()
        win.resizeDocks([left], [max(dock_width(left), dock_width(right))], Qt.Orientation.Horizontal)
        left.raise_()
        QTimer.singleShot(0, left.raise_)  # again once shown (a window not shown yet may keep another tab)
    else:
        win.addDockWidget(Qt.DockWidgetArea.LeftDockWidgetArea, left)
        win.addDockWidget(Qt.DockWidgetArea.RightDockWidgetArea, right)
        left.show()
        right.show()
        win.resizeDocks([left, right], [dock_width(left), dock_width(right)], Qt.Orientation.Horizontal)
    return tab


@dataclass(frozen=True)
class LayoutStore:
    """Where the window's dock layout is remembered (see the module docstring)."""

    path: Path

    @classmethod
    def default(cls) -> "LayoutStore":
        return cls(default_layout_path())

    def save(self, win: QMainWindow) -> bool:
        """Write ``win``'s geometry and dock state; False (logged) when the file cannot be written."""
        data = {"version": LAYOUT_VERSION,
                "state": base64.b64encode(bytes(win.saveState(LAYOUT_VERSION))).decode("ascii"),
                "geometry": base64.b64encode(bytes(win.saveGeometry())).decode("ascii")}
        try:
            with atomic_path(self.path, suffix=".json") as tmp:
                tmp.write_text(json.dumps(data, indent=1))
        except OSError as e:
            log.warning("viewer: could not save the layout to %s: %s", self.path, e)
            return False
        return True

    def load(self) -> tuple[QByteArray, QByteArray] | None:
        """``(state, geometry)`` saved before, or None (no file, another version, unreadable)."""
        try:
            data = json.loads(self.path.read_text())
            if data.get("version") != LAYOUT_VERSION:
                return None
            return (QByteArray(base64.b64decode(data["state"])), QByteArray(base64.b64decode(data["geometry"])))
        except FileNotFoundError:
            return None
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as e:
            log.warning("viewer: ignoring the unreadable layout file %s: %s", self.path, e)
            return None

    def restore(self, win: QMainWindow) -> bool:
        """Apply the saved layout to ``win``; False when there is none (or it does not fit)."""
        saved = self.load()
        if saved is None:
            return False
        state, geometry = saved
        win.restoreGeometry(geometry)
        return bool(win.restoreState(state, LAYOUT_VERSION))

    def forget(self) -> None:
        """Delete the saved layout (the next run starts with the default)."""
        try:
            self.path.unlink()
        except FileNotFoundError:
            pass
