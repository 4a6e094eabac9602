"""The 3D view's Qt widget: a pyvista plotter in a *native* child window.

``pyvistaqt.QtInteractor`` draws VTK into a ``QOpenGLWidget``. Qt then composites the
whole top-level window through OpenGL every time anything in it repaints (a map panel,
the timeline): on software OpenGL (Mesa llvmpipe under Xvfb) that composition of the
1280 x 800 window costs 15-25 ms per frame and makes every panel repaint as expensive as
a full frame. :class:`NativeInteractor` is the classic VTK arrangement instead: VTK's
``QVTKRenderWindowInteractor`` (a ``QWidget`` with its own native X11 window) and a plain
``vtkRenderWindow`` that renders and swaps into that window directly, so the rest of the
window keeps Qt's raster backing store and a panel repaint only copies its own pixels.

:func:`make_interactor` picks it on X11 (``xcb``) and falls back to
``pyvistaqt.QtInteractor`` elsewhere (Wayland, where native child GL windows do not work,
and macOS / Windows) or when ``SSOMOTION_VIEWER_WIDGET=qt``. Both are pyvista plotters
and Qt widgets with the same interface for the viewer (``render``, ``screenshot``,
``iren``, ``add_mesh``...).

Grabbing a native GL child window with ``QWidget.grab`` gives a blank area;
:meth:`viewer.window.MainWindow.grab_window` paints the render window's own pixels in.
"""

from __future__ import annotations

import contextlib
import logging
import os
from typing import Any

from pyvista import global_theme
from pyvista.plotting import BasePlotter
from pyvista.plotting.render_window_interactor import RenderWindowInteractor

log = logging.getLogger(__name__)

#: Environment variable choosing the widget: ``qt`` (pyvistaqt, the default) or ``native``
#: (X11 only; faster, but under Xvfb its screenshots read back noise, so it is opt-in).
ENV_WIDGET = "SSOMOTION_VIEWER_WIDGET"


@contextlib.contextmanager
def _no_base_plotter_init():
    """PySide continues the cooperative ``__init__`` chain past the Qt base into
    ``BasePlotter.__init__`` (without arguments); skip that call, the real one follows."""
    real = BasePlotter.__init__
    BasePlotter.__init__ = lambda self, *a, **k: None  # type: ignore[method-assign]
    try:
        yield
    finally:
        BasePlotter.__init__ = real  # type: ignore[method-assign]


class _Inert:
    """Stands in for the VTK interactor after close (Qt may still deliver leave events)."""

    def __getattr__(self, item: str) -> Any:
        return lambda *args, **kwargs: None


def _native_base():
    import vtkmodules.qt

    if getattr(vtkmodules.qt, "QVTKRWIBase", "QWidget") != "QWidget":
        raise ImportError("vtkmodules.qt.QVTKRWIBase is not QWidget")
    from vtkmodules.qt.QVTKRenderWindowInteractor import QVTKRenderWindowInteractor

    return QVTKRenderWindowInteractor


def _native_class():
    base = _native_base()

    class NativeInteractor(base, BasePlotter):  # type: ignore[misc, valid-type]
        """A pyvista plotter drawing into a native child window of the Qt window."""

        def __init__(self, parent=None, multi_samples: int | None = None) -> None:
            with _no_base_plotter_init():
                base.__init__(self, parent)
            BasePlotter.__init__(self)
            rw = self.GetRenderWindow()
            self.ren_win = rw
            rw.SetMultiSamples(global_theme.multi_samples if multi_samples is None else int(multi_samples))
            for renderer in self.renderers:
                renderer.view_isometric()
                rw.AddRenderer(renderer)
            self.background_color = global_theme.background
            self.iren = RenderWindowInteractor(self, interactor=rw.GetInteractor())
            self.iren.initialize()
            self.enable_trackball_style()
            self._first_time = False  # BasePlotter: rendering is set up

        def render(self) -> None:
            """Render now (on the GUI thread; VTK swaps into the native window)."""
            if getattr(self, "_closed", False) or self.render_window is None:
                return
            self._rendered = True
            BasePlotter.render(self)

        def paintEvent(self, ev) -> None:  # noqa: N802 - Qt
            if not getattr(self, "_closed", False):
                super().paintEvent(ev)

        def resizeEvent(self, ev) -> None:  # noqa: N802 - Qt
            if not getattr(self, "_closed", False):
                super().resizeEvent(ev)

        def close(self) -> None:  # type: ignore[override]
            """Release VTK's window and GL context, then close the widget."""
            if getattr(self, "_closed", True):
                return
            BasePlotter.close(self)
            base.close(self)
            # drop the VTK window now (its X display connection closes with it), not at exit
            self._Iren = _Inert()
            self._RenderWindow = None

        def closeEvent(self, ev) -> None:  # noqa: N802 - Qt
            if not getattr(self, "_closed", True):
                self.close()
            ev.accept()

    return NativeInteractor


def widget_kind() -> str:
    """``native`` or ``qt``: which widget :func:`make_interactor` creates now."""
    choice = os.environ.get(ENV_WIDGET, "").strip().lower()
    if choice == "native":
        from PySide6.QtGui import QGuiApplication

        return "native" if QGuiApplication.platformName() == "xcb" else "qt"
    return "qt"


def make_interactor(parent, multi_samples: int | None = None):
    """The 3D view widget (a pyvista plotter) for ``parent``; see the module docstring."""
    if widget_kind() == "native":
        try:
            return _native_class()(parent, multi_samples=multi_samples)
        except ImportError as e:  # a VTK build without its Qt module: the pyvistaqt widget works too
            log.info("viewer: native VTK widget unavailable (%s); using pyvistaqt", e)
    from pyvistaqt import QtInteractor

    kwargs = {} if multi_samples is None else {"multi_samples": int(multi_samples)}
    # no auto-update timer: the window renders when something changed, VTK renders camera moves
    return QtInteractor(parent, auto_update=False, **kwargs)
