"""Clicks in the 3D view: telling a click from a drag (:class:`ClickTracker`) and what a
click did (:class:`ClickResult`, with the task menu's :class:`TaskOption` entries).
:meth:`viewer.session.Session.click` makes the results.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from viewer.picking import Hit

# =========================================================================== value types
TASK_ACTIONS = ("sit", "lie", "walk")


@dataclass(frozen=True)
class TaskOption:
    action: str
    text: str
    enabled: bool


@dataclass(frozen=True)
class ClickResult:
    """What a click did: ``goal`` (walk goal set), ``start`` (start moved), ``object``
    (choose a task from ``options``), ``ignored`` (a wall...), ``miss`` (nothing hit)."""

    kind: str
    hit: Hit | None = None
    options: tuple[TaskOption, ...] = ()
    message: str = ""


# =========================================================================== click vs drag
@dataclass(frozen=True)
class Click:
    x: float
    y: float
    button: str
    shift: bool


class ClickTracker:
    """Tells a click (press and release without moving) from a drag (camera rotation).

    ``press``, ``move`` and ``release`` take widget pixel positions. A press followed by a
    release counts as a click when the pointer never went farther than ``tolerance_px``
    from the press position in between; anything else is a drag and sets no goal.
    """

    def __init__(self, tolerance_px: float = 4.0):
        self.tolerance_px = float(tolerance_px)
        self._press: tuple[float, float, str, bool] | None = None
        self._max_dist = 0.0

    @property
    def pressed(self) -> bool:
        return self._press is not None

    @property
    def dragging(self) -> bool:
        return self._press is not None and self._max_dist > self.tolerance_px

    @property
    def press_position(self) -> tuple[float, float] | None:
        return None if self._press is None else self._press[:2]

    def press(self, x: float, y: float, button: str = "left", shift: bool = False) -> None:
        self._press = (float(x), float(y), button, bool(shift))
        self._max_dist = 0.0

    def move(self, x: float, y: float) -> bool:
        """Track the pointer; returns whether the gesture is (now) a drag."""
        if self._press is not None:
            self._max_dist = max(self._max_dist, math.hypot(x - self._press[0], y - self._press[1]))
        return self.dragging

    def release(self, x: float, y: float) -> Click | None:
        """End the gesture; a :class:`Click` at the release position, or None for a drag
        (or a release without a press)."""
        if self._press is None:
            return None
        self.move(x, y)
        px, py, button, shift = self._press
        is_click = not self.dragging
        self._press, self._max_dist = None, 0.0
        return Click(float(x), float(y), button, shift) if is_click else None

    def cancel(self) -> None:
        self._press, self._max_dist = None, 0.0
