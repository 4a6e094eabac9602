"""What the viewer session and its parts share: the :class:`Change` notifications, the
:class:`Status` line and :class:`Cancelled` (a worker step cut short).

Its own module, so that :mod:`viewer.session` and the parts it is made of
(:mod:`viewer.playback`, :mod:`viewer.layers`, :mod:`viewer.analysis`,
:mod:`viewer.rollout_driver`) all import it and not each other.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import Callable


# =========================================================================== notifications
class Change(str, Enum):
    """What changed; observers get one per change (several per command are possible)."""

    SCENE = "scene"  # a scene was loaded (everything else may have changed with it)
    START = "start"  # start pose
    GOAL = "goal"  # walk goal
    TASK = "task"  # pending task (sit / lie / walk to an object)
    INSTRUCTION = "instruction"
    MOTION = "motion"  # motion loaded / grown / cleared
    FRAME = "frame"  # the body shown (frame index or start pose) -> body, sensor box, maps
    PLAYBACK = "playback"  # playing / paused, fps, loop
    LAYERS = "layers"  # layer switches
    DISPLAY = "display"  # scene colours, wall mode, map modes
    PATH = "path"  # planned path
    ROLLOUT = "rollout"  # rollout progress (round, denoising preview)
    COMPARE = "compare"  # the second motion of an A/B comparison (viewer.compare)
    STATUS = "status"  # status line


Observer = Callable[[Change], None]


@dataclass(frozen=True)
class Status:
    """The status line: ``level`` is ``info`` or ``error``."""

    text: str = ""
    level: str = "info"

    def __str__(self) -> str:
        return self.text

    @property
    def is_error(self) -> bool:
        return self.level == "error"


class Cancelled(Exception):
    """Raised by a prepare step when its ``cancelled()`` callback says so."""
