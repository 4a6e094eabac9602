"""The viewer's rollout protocol: what a session asks a synthesis backend for
(:class:`RolloutRequest`, with the :class:`StartPose` and the clicked :class:`Task`) and
the events a backend yields (:class:`RoundStarted`, :class:`DenoisingStep`,
:class:`RoundDone`, :class:`TaskSwitched`, :class:`PathPlanned`, :class:`Finished`).

Its own module, so that the session (:mod:`viewer.session`) and the synthesis backend
(:mod:`viewer.backend`) both import it and not each other.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Protocol, Union

import numpy as np

from ssomotion.conventions import FPS, HISTORY_FRAMES, ROUND_FRAMES
from ssomotion.occupancy.sso import SceneOccupancy
from ssomotion.occupancy.triplane import TriPlaneMaps
from ssomotion.scene.scene import Scene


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


@dataclass(frozen=True, eq=False)
class RoundStarted:
    """A round of synthesis begins; ``maps`` are the tri-plane maps the model gets,
    ``frame_offset`` the motion frame the round starts at."""

    round: int
    frame_offset: int
    maps: TriPlaneMaps | None = None
    task_index: int = 0


@dataclass(frozen=True, eq=False)
class DenoisingStep:
    """One denoising step of the current round: ``x_t`` in the model's own representation
    (opaque here), ``x0`` the predicted clean motion as body parameters ``(N, 69)``."""

    round: int
    step: int
    num_steps: int
    x_t: Any
    x0: np.ndarray


@dataclass(frozen=True, eq=False)
class RoundDone:
    """A round finished: its new frames ``params (N, 69)`` (``joints (N, 22, 3)`` or None)
    are appended to the motion."""

    round: int
    params: np.ndarray
    joints: np.ndarray | None = None
    fps: float = float(FPS)
    round_frames: int = ROUND_FRAMES
    history: int = HISTORY_FRAMES


@dataclass(frozen=True)
class TaskSwitched:
    """The rollout moved on to task ``task_index`` (``action`` on ``target``)."""

    task_index: int
    action: str
    target: str = ""
    instance: int = -1


@dataclass(frozen=True, eq=False)
class PathPlanned:
    """A navigation path was planned: ``points (K, 3)`` world, metres."""

    points: np.ndarray


@dataclass(frozen=True, eq=False)
class Finished:
    """The rollout is complete; ``params``/``joints`` (optional) are the final motion and
    ``motion_path`` the ``.npz`` written, if any."""

    motion_path: Path | None = None
    params: np.ndarray | None = None
    joints: np.ndarray | None = None
    fps: float = float(FPS)


RolloutEvent = Union[RoundStarted, DenoisingStep, RoundDone, TaskSwitched, PathPlanned, Finished]


class RolloutBackend(Protocol):
    """A synthesis backend: ``backend(request)`` returns the events of one rollout, lazily
    (each ``next()`` does the work up to the next event)."""

    name: str

    def __call__(self, request: RolloutRequest) -> Iterator[RolloutEvent]: ...
