"""Finding a display for the window: the user's own, a private Xvfb, or none."""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from pathlib import Path


def have_display() -> bool:
    """Whether an X11 / Wayland display is configured in the environment."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


class PrivateXvfb:
    """A private Xvfb server on a free display number, for screenshots without a display.

    Use as a context manager; it sets ``DISPLAY`` while open and restores it after.
    """

    def __init__(self, size: tuple[int, int] = (1600, 1000)):
        self.size = size
        self.proc: subprocess.Popen | None = None
        self.display: str | None = None
        self._old: str | None = None

    @staticmethod
    def available() -> bool:
        return shutil.which("Xvfb") is not None

    def __enter__(self) -> "PrivateXvfb":
        w, h = self.size
        for n in range(90, 141):
            if Path(f"/tmp/.X{n}-lock").exists() or Path(f"/tmp/.X11-unix/X{n}").exists():
                continue
            self.proc = subprocess.Popen(["Xvfb", f":{n}", "-screen", "0", f"{w}x{h}x24", "-nolisten", "tcp"],
                                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            sock = Path(f"/tmp/.X11-unix/X{n}")
            for _ in range(100):
                if sock.exists() or self.proc.poll() is not None:
                    break
                time.sleep(0.05)
            time.sleep(0.1)
            if sock.exists() and self.proc.poll() is None:
                break  # ours is running (a concurrent Xvfb that took the number would have made ours exit)
            self.__exit__()
        else:
            raise RuntimeError("no free X display number in :90-:140 (or Xvfb did not start)")
        self.display = f":{n}"
        self._old = os.environ.get("DISPLAY")
        os.environ["DISPLAY"] = self.display
        return self

    def __exit__(self, *exc) -> None:
        if self.proc is not None:
            self.proc.terminate()
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
            self.proc = None
        if self.display is not None:
            if self._old is None:
                os.environ.pop("DISPLAY", None)
            else:
                os.environ["DISPLAY"] = self._old
            self.display = None
