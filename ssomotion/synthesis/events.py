"""The events of a rollout and its result: what :class:`~ssomotion.synthesis.rollout.Rollout`
yields (and :meth:`~ssomotion.synthesis.api.Synthesizer.events`, which puts the plan's
paths first), read by the CLI's progress loop, the benchmarks and the viewer alike.

* :class:`PathPlanned` - a planned walk's path (from the plan, before the first round).
* :class:`RoundStarted` - a round begins (its anchor, maps, where its frames join).
* :class:`DenoiseStepEvent` - one denoising step (the predicted clean motion).
* :class:`RoundDone` - a round's frames joined to the motion.
* :class:`TaskSwitched` - a sample is done with a task (and which comes next).
* :class:`Finished` - the :class:`RolloutResult` (after the clean-up passes).

Its own module with nothing heavy imported (numpy only; torch appears in annotations), so
a consumer such as the viewer's session reads the events without loading the model stack.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Callable, Union

import numpy as np

from ssomotion.conventions import FPS, HISTORY_FRAMES, ROUND_FRAMES

if TYPE_CHECKING:  # annotations only
    import torch

    from ssomotion.occupancy.frame import BodyFrame
    from ssomotion.occupancy.triplane import TriPlaneMaps


@dataclass(frozen=True, eq=False)
class PathPlanned:
    """Sample ``sample``'s task ``task_index`` walks along ``points (K, 3)``: its planned
    path's waypoints, world, metres, on the floor (z = the rollout's floor height)."""

    points: np.ndarray
    task_index: int = 0
    sample: int = 0


@dataclass(frozen=True)
class RoundStarted:
    """A round begins for the running ``samples``; task, action, anchor and maps are those of
    the first of them (sample 0 while it runs). ``frame_offset``: where the round's frames
    join that sample's motion, i.e. the frames it had before (0 in the first round, whose
    history is the start pose and becomes the motion's first frames)."""

    round: int
    task_index: int
    action: str
    frame: BodyFrame  # anchor of samples[0]
    maps: TriPlaneMaps  # samples[0]'s maps at the anchor
    samples: tuple[int, ...] = (0,)
    frame_offset: int = 0


def _as_array(x) -> np.ndarray:
    """A world motion given as is (a tensor or an array) as a numpy array."""
    return x.detach().cpu().numpy() if hasattr(x, "detach") else np.asarray(x)


@dataclass(frozen=True, eq=False)
class DenoiseStepEvent:
    """One denoising step. ``x_t`` / ``x0`` are ``(R, S, 69)`` in the world frame, converted
    from the model's canonical frame by ``to_world`` only when first read (most consumers
    never look; each is converted once); row j is sample ``samples[j]`` (the R samples still
    running). ``to_world`` None: the tensors are in the world frame already."""

    round: int
    step: int
    num_steps: int
    t: int
    x_t_canonical: torch.Tensor
    x0_canonical: torch.Tensor
    guidance_loss: np.ndarray | None
    to_world: Callable[[torch.Tensor], np.ndarray] | None = field(repr=False, default=None)
    samples: tuple[int, ...] = (0,)

    @cached_property
    def x_t(self) -> np.ndarray:
        return (self.to_world or _as_array)(self.x_t_canonical)

    @cached_property
    def x0(self) -> np.ndarray:
        return (self.to_world or _as_array)(self.x0_canonical)


@dataclass(frozen=True)
class RoundDone:
    """Round ``round`` is joined to the motion: ``params (B, T, 69)`` is each sample's motion
    so far, world (shorter samples padded with their last frame); the rollout's rounds are
    ``round_frames`` (S) frames long with ``history`` (H) of them carried over."""

    round: int
    task_index: int  # of the round's first running sample (sample 0 while it runs)
    params: np.ndarray
    round_frames: int = ROUND_FRAMES
    history: int = HISTORY_FRAMES


@dataclass(frozen=True)
class TaskSwitched:
    """Sample ``sample`` is done with task ``task_index``; ``next_index`` is the task it goes
    on to (None: that was its last), whose action and instruction text are ``next_action``
    and ``next_target`` (empty without one)."""

    task_index: int
    next_index: int | None
    reason: str  # "reached" or "timeout"
    sample: int = 0
    next_action: str = ""
    next_target: str = ""


@dataclass(frozen=True)
class RolloutResult:
    """The rolled-out motion of B samples; T is the longest sample's length.

    Attributes:
        params: ``(B, T, 69) float32`` world motion of each sample, a shorter one padded by
            repeating its last frame (:meth:`sample` gives it unpadded).
        lengths: ``(B,) int`` frames of each sample's own motion.
        sample_actions: per sample, ``(T,)`` action name per frame (padded likewise).
        sample_tasks: ``(B, T) int`` task index per frame (padded likewise).
        sample_timeouts: per sample, the indices of the tasks that hit their round cap.
        rounds: rounds run (those of the longest sample).
        actions, tasks, timeouts: sample 0's (properties).
    """

    params: np.ndarray
    lengths: np.ndarray
    sample_actions: tuple[tuple[str, ...], ...]
    sample_tasks: np.ndarray
    sample_timeouts: tuple[tuple[int, ...], ...]
    rounds: int
    fps: int = FPS

    @property
    def actions(self) -> tuple[str, ...]:
        return self.sample_actions[0]

    @property
    def tasks(self) -> np.ndarray:
        return self.sample_tasks[0]

    @property
    def timeouts(self) -> tuple[int, ...]:
        return self.sample_timeouts[0]

    def sample(self, i: int) -> np.ndarray:
        """``(lengths[i], 69)`` sample i's own motion."""
        return self.params[i, : int(self.lengths[i])]


@dataclass(frozen=True)
class Finished:
    """The rollout is complete: ``result`` is the final motion (after the clean-up passes)."""

    result: RolloutResult


Event = Union[PathPlanned, RoundStarted, DenoiseStepEvent, RoundDone, TaskSwitched, Finished]
