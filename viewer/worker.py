"""Heavy work off the GUI thread: a ``QThread`` running one prepare step with progress and
cancellation (loading / voxelising scenes, reading motions, rollout steps)."""

from __future__ import annotations

import logging
import traceback
from typing import Any, Callable

from PySide6.QtCore import QThread, Signal

from viewer.session import Cancelled

log = logging.getLogger(__name__)

#: ``fn(progress, cancelled)``: ``progress(fraction, text)`` reports, ``cancelled()`` polls.
JobFn = Callable[[Callable[[float, str], None], Callable[[], bool]], Any]


class Worker(QThread):
    """Runs ``fn`` on its own thread; results arrive on the GUI thread via the signals.

    A cancelled job's result is dropped (``cancelled`` is emitted instead of ``done``), even
    when ``fn`` could not stop early, unless ``partial_on_cancel``: then ``fn`` is trusted to
    return what it has when cancelled, and ``done`` delivers it.
    """

    progress = Signal(float, str)
    done = Signal(object)
    failed = Signal(object)  # the exception
    cancelled = Signal()

    def __init__(self, name: str, fn: JobFn, parent=None, partial_on_cancel: bool = False):
        super().__init__(parent)
        self.name = name
        self.fn = fn
        self.partial_on_cancel = partial_on_cancel
        self._cancel = False

    def cancel(self) -> None:
        self._cancel = True

    @property
    def is_cancelled(self) -> bool:
        return self._cancel

    def run(self) -> None:
        try:
            result = self.fn(lambda f, t: self.progress.emit(float(f), str(t)), lambda: self._cancel)
        except Cancelled:
            self.cancelled.emit()
            return
        except Exception as e:  # reported in the status bar; bugs also logged with a traceback
            if not _is_user_error(e):
                log.error("viewer: %s failed:\n%s", self.name, traceback.format_exc())
            if self._cancel:
                self.cancelled.emit()
            else:
                self.failed.emit(e)
            return
        if self._cancel and not self.partial_on_cancel:
            self.cancelled.emit()
        else:
            self.done.emit(result)


def _is_user_error(e: Exception) -> bool:
    from ssomotion.errors import SSOMotionError

    return isinstance(e, SSOMotionError)
