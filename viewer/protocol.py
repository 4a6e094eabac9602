"""What the viewer asks a synthesis backend for: :class:`RolloutRequest`, with the
:class:`StartPose` and the clicked :class:`Task`; and :class:`RolloutBackend`, the callable
that turns a request into the events of one rollout. The events are the library's own
(:mod:`ssomotion.synthesis.events`: ``PathPlanned``, ``RoundStarted``, ``DenoiseStepEvent``,
``RoundDone``, ``TaskSwitched``, ``Finished``); the viewer has no event types of its own.

Its own module, so that the session (:mod:`viewer.session`) and the synthesis backend
(:mod:`viewer.backend`) both import it and not each other.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Protocol

from ssomotion.occupancy.sso import SceneOccupancy
from ssomotion.scene.scene import Scene
from ssomotion.synthesis.events import Event as RolloutEvent


@dataclass(frozen=True)
class StartPose:
    """Where the body starts: pelvis over ``(x, y)``, soles on ``floor_z``, facing
    ``heading_deg`` (0 = world +y, counter-clockwise positive; 90 faces -x)."""

    x: float
    y: float
    heading_deg: float = 0.0
    floor_z: float = 0.0


@dataclass(frozen=True)
class Task:
    """A pending interaction task chosen in the viewer (parsed and run by synthesis).

    Attributes:
        action: ``sit``, ``lie`` or ``walk``.
        target: human-readable target (``armchair #4``).
        instance: object instance id, -1 when the scene has no instances.
        label: global label id of the clicked surface.
        point: ``(3,)`` the clicked point, metres.
    """

    action: str
    target: str
    instance: int
    label: int
    point: tuple[float, float, float]

    def describe(self) -> str:
        verb = {"sit": "sit on", "lie": "lie on", "walk": "walk to"}.get(self.action, self.action)
        return f"{verb} {self.target}"


@dataclass(frozen=True)
class RolloutRequest:
    """What the viewer asks a synthesis backend to do."""

    scene: Scene | None
    occupancy: SceneOccupancy
    scene_path: Path | None
    start: StartPose
    goal: tuple[float, float, float] | None
    task: Task | None
    instruction: str
    checkpoint: Path | None
    seed: int = 0


class RolloutBackend(Protocol):
    """A synthesis backend: ``backend(request)`` returns the events of one rollout
    (:mod:`ssomotion.synthesis.events`, the same types the library's rollout yields), lazily
    (each ``next()`` does the work up to the next event)."""

    name: str

    def __call__(self, request: RolloutRequest) -> Iterator[RolloutEvent]: ...
