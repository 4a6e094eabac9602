"""Shared Qt test set-up: a real QApplication on the X display that `make test` starts
(scripts/with-display.sh runs Xvfb); without one the GUI tests skip, but fail under CI."""

from __future__ import annotations

import os

import pytest


def require_display() -> None:
    if os.environ.get("DISPLAY"):
        return
    msg = "no X display (run the tests under scripts/with-display.sh, as `make test` does)"
    if os.environ.get("CI"):
        pytest.fail(msg + "; under CI the viewer tests must run")
    pytest.skip(msg)


@pytest.fixture(scope="module")
def qapp():
    require_display()
    os.environ.setdefault("QT_QPA_PLATFORM", "xcb")
    from PySide6.QtWidgets import QApplication

    return QApplication.instance() or QApplication(["ssomotion-tests"])
