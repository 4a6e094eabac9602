"""``Record video…``: the 3D view as it is now (camera, layers, the ghost, the follow
camera) over every frame of the motion, to an mp4.

VTK renders on the GUI thread, so :class:`VideoRecorder` is not a worker: it renders one
frame per event-loop turn (``QTimer.singleShot(0)``), which keeps the window responsive
and lets Cancel stop it between frames. The file is written atomically
(:func:`ssomotion.io.atomic_path`): a cancelled or failed recording leaves nothing behind.
The mp4 is written by :func:`ssomotion.render.offscreen.mp4_writer`, as
:func:`ssomotion.synthesis.video.render_motion_video` writes its videos (imageio's ffmpeg,
H.264).
"""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Callable

import numpy as np
from PySide6.QtCore import QObject, QTimer, Signal

from ssomotion.io import atomic_path
from ssomotion.render.offscreen import MACRO_BLOCK, mp4_writer


def crop_to_blocks(img: np.ndarray) -> np.ndarray:
    """``(H, W, 3+)`` -> ``(H', W', 3) uint8`` with ``H', W'`` multiples of :data:`MACRO_BLOCK`
    (the bottom / right rows cut)."""
    h, w = (img.shape[0] // MACRO_BLOCK) * MACRO_BLOCK, (img.shape[1] // MACRO_BLOCK) * MACRO_BLOCK
    return np.ascontiguousarray(img[:h, :w, :3], np.uint8)


class VideoRecorder(QObject):
    """Render ``frames`` with ``render(i) -> (H, W, 3) uint8`` into ``path`` at ``fps``.

    Signals: ``progress(fraction, text)`` after each frame; ``finished(path or None,
    message)`` at the end (None: cancelled or failed, ``message`` says which)."""

    progress = Signal(float, str)
    finished = Signal(object, str)

    def __init__(self, path: str | Path, frames: range, fps: float, render: Callable[[int], np.ndarray], parent=None):
        super().__init__(parent)
        self.path, self.frames, self.fps, self.render = Path(path), frames, float(fps), render
        self._stack: contextlib.ExitStack | None = None
        self._writer = None
        self._k = 0
        self._cancel = False
        self.written = 0

    def start(self) -> None:
        self._stack = contextlib.ExitStack()
        tmp = self._stack.enter_context(atomic_path(self.path, suffix=".mp4"))
        self._writer = mp4_writer(tmp, self.fps)
        QTimer.singleShot(0, self._step)

    def cancel(self) -> None:
        self._cancel = True

    def _step(self) -> None:
        if self._cancel:
            self._end(None, f"recording {self.path.name}: cancelled, nothing written")
            return
        try:
            i = self.frames[self._k]
            self._writer.append_data(crop_to_blocks(self.render(i)))
        except Exception as e:  # ffmpeg or the renderer failed: drop the file, say why
            self._end(None, f"recording {self.path.name}: {type(e).__name__}: {e}")
            return
        self._k += 1
        self.written = self._k
        self.progress.emit(self._k / len(self.frames), f"recording frame {self._k}/{len(self.frames)}")
        if self._k >= len(self.frames):
            self._end(self.path, f"recorded {self._k} frames to {self.path}")
        else:
            QTimer.singleShot(0, self._step)

    def _end(self, path: Path | None, message: str) -> None:
        writer, stack = self._writer, self._stack
        self._writer = self._stack = None
        ok = path is not None
        try:
            if writer is not None:
                writer.close()
        except Exception as e:
            ok, message = False, f"recording {self.path.name}: {type(e).__name__}: {e}"
        if stack is not None:
            if ok:
                stack.close()  # moves the finished file into place
            else:
                stack.__exit__(RuntimeError, RuntimeError(message), None)  # removes the temporary file
        self.finished.emit(self.path if ok else None, message)
