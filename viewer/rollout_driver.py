"""Rollouts (synthesis) in the viewer: finding the backend (:func:`find_rollout_backend`),
starting a rollout with the session's start, goal, task and instruction, pulling the
library's rollout events (:mod:`ssomotion.synthesis.events`) off the backend (worker-safe)
and applying them to the session as they are, following sample 0: :class:`RolloutDriver`,
one part of :class:`viewer.session.Session` (``session.rollout_driver``; the session
forwards its commands and state), with the progress of the running rollout in
:class:`RolloutState`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator

import numpy as np

from ssomotion.conventions import FPS, MOTION_DIM
from ssomotion.errors import SSOMotionError
from ssomotion.occupancy.triplane import TriPlaneMaps
from ssomotion.synthesis.events import DenoiseStepEvent, Finished, PathPlanned, RoundDone, RoundStarted, TaskSwitched
from viewer.changes import Change
from viewer.motion import MotionTrack
from viewer.protocol import RolloutBackend, RolloutEvent, RolloutRequest

NEEDS_CHECKPOINT = "needs a checkpoint (synthesis module)"

#: A planned path is drawn this far above the floor the rollout plans on, metres.
PATH_LIFT = 0.02

#: What :meth:`Session.pull_rollout` returns last when a backend's events end without a
#: ``Finished`` (applying it ends the rollout, keeping the motion so far).
ENDED = "ended"


def find_rollout_backend(checkpoint: str | Path | None) -> tuple[RolloutBackend | None, str]:
    """``(backend, "")`` for ``checkpoint`` (default: the shipped one, when it exists), or
    ``(None, reason)`` while synthesis or the checkpoint is missing."""
    try:
        from ssomotion.synthesis.api import DEFAULT_CHECKPOINT
        from viewer.backend import SynthesisBackend
    except Exception as e:  # a broken synthesis install must not break the viewer
        return None, f"{NEEDS_CHECKPOINT}: synthesis does not import ({type(e).__name__}: {e})"
    path = Path(checkpoint) if checkpoint is not None else DEFAULT_CHECKPOINT
    if not path.is_file():
        return None, f"{NEEDS_CHECKPOINT}: {path} not found"
    return SynthesisBackend(path), ""


@dataclass
class RolloutState:
    """Progress of the running rollout."""

    events: Iterator[RolloutEvent]
    round: int = -1
    frame_offset: int = 0
    step: int = 0
    num_steps: int = 0
    #: the denoising step shown (None between rounds); its x0 is converted when first read
    preview: DenoiseStepEvent | None = None
    round_maps: TriPlaneMaps | None = None
    task_index: int = 0
    finished: bool = False
    #: frames of sample 0's motion taken from the rounds so far (a round adds the ones past it)
    frames: int = 0

    @property
    def preview_x0(self) -> np.ndarray | None:
        """``(S, 69)`` the shown step's predicted clean motion of sample 0, world."""
        ev = self.preview
        if ev is None or 0 not in ev.samples:
            return None
        return np.asarray(ev.x0[ev.samples.index(0)], np.float32).reshape(-1, MOTION_DIM)


class RolloutDriver:
    """The rollouts of a :class:`~viewer.session.Session` (``session``: its owner, whose
    scene, start, goal, task and instruction a rollout starts from and whose motion, frame
    and path the events update).

    Args:
        session: the owner.
        rollout_backend: a backend to use instead of looking one up (tests, plug-ins);
            None: :func:`find_rollout_backend` for the session's checkpoint.

    Attributes:
        rollout_backend: the backend, or None (then ``rollout_unavailable`` says why).
        rollout: the running (or finished) rollout, or None.
    """

    def __init__(self, session, rollout_backend: RolloutBackend | None = None):
        self.session = session
        if rollout_backend is not None:
            self.rollout_backend, self.rollout_unavailable = rollout_backend, ""
        else:
            self.rollout_backend, self.rollout_unavailable = find_rollout_backend(session.checkpoint)
        self.rollout: RolloutState | None = None

    @property
    def can_synthesize(self) -> bool:
        return self.rollout_backend is not None and self.session.prepared is not None

    def rollout_request(self, seed: int = 0) -> RolloutRequest:
        s, p = self.session, self.session.prepared
        assert p is not None
        return RolloutRequest(p.scene, p.occupancy, p.source, s.start, s.goal, s.task, s.instruction, s.checkpoint, seed)

    def start_rollout(self, seed: int = 0) -> bool:
        """Begin a rollout with the current start, goal, task and instruction."""
        if self.rollout_backend is None:
            self.session.error(self.rollout_unavailable or NEEDS_CHECKPOINT)
            return False
        if self.session.prepared is None:
            self.session.error("load a scene first")
            return False
        try:
            events = iter(self.rollout_backend(self.rollout_request(seed)))
        except SSOMotionError as e:
            self.session.error(f"synthesis: {e}")
            return False
        self.rollout = RolloutState(events)
        self.session.apply_motion(None)
        self.session.info("synthesis started")
        self.session.notify(Change.ROLLOUT)
        return True

    def pull_rollout(self, until: str = "step", cancelled: Callable[[], bool] | None = None,
                     on_event: Callable[[RolloutEvent], None] | None = None) -> list[RolloutEvent]:
        """Run the rollout up to the next ``step`` (denoising step), ``round`` (round done)
        or ``all`` (finished) and return the events on the way, without applying them
        (worker-safe: it only advances the backend's iterator). ``on_event(ev)`` sees each
        event as it comes (progress); when ``cancelled()`` turns true the events so far are
        returned (the iterator stays where it is, so applying them keeps the state whole).
        Events ending without a ``Finished`` end with :data:`ENDED`."""
        if self.rollout is None or self.rollout.finished:
            return []
        stop = {"step": (DenoiseStepEvent, RoundDone, Finished), "round": (RoundDone, Finished), "all": (Finished,)}[until]
        out: list[RolloutEvent] = []
        for ev in self.rollout.events:
            out.append(ev)
            if on_event is not None:
                on_event(ev)
            if isinstance(ev, stop) or (cancelled is not None and cancelled()):
                break
        else:
            out.append(ENDED)
        if out and isinstance(out[-1], DenoiseStepEvent):
            out[-1].x0  # the step to show: its world x0 converted here (the worker), not when drawn
        return out

    def apply_rollout_event(self, ev: RolloutEvent) -> None:
        """Update the session from one rollout event."""
        s, r = self.session, self.rollout
        if r is None:
            return
        if isinstance(ev, RoundStarted):
            r.round, r.frame_offset, r.round_maps, r.task_index = ev.round, ev.frame_offset, ev.maps, ev.task_index
            r.step, r.preview = 0, None
            s.info(f"round {ev.round} started at frame {ev.frame_offset}")
        elif isinstance(ev, DenoiseStepEvent):
            r.step, r.num_steps, r.preview = ev.step, ev.num_steps, ev
            s.info(f"round {ev.round}: denoising step {ev.step + 1}/{ev.num_steps}")
        elif isinstance(ev, RoundDone):
            so_far = np.asarray(ev.params[0], np.float32).reshape(-1, MOTION_DIM)  # sample 0's motion so far
            params, r.frames = so_far[r.frames:], len(so_far)
            joints = np.asarray(s.body.joints(params), np.float32)
            if s.motion is None:
                motion = MotionTrack(params, joints, float(FPS), round_frames=ev.round_frames, history=ev.history)
            else:
                motion = s.motion.appended(params, joints)
            s.motion, s.playback.showing, s.playback.playing = motion, "motion", False
            s.playback.frame_index = len(motion) - 1
            r.preview = None
            s.info(f"round {ev.round} done: {len(motion)} frames")
            s.notify(Change.MOTION, Change.FRAME)
        elif isinstance(ev, TaskSwitched):
            if ev.sample == 0 and ev.next_index is not None:
                r.task_index = ev.next_index
                s.info(f"task {ev.next_index}: {ev.next_action} {ev.next_target}".rstrip())
        elif isinstance(ev, PathPlanned):
            if ev.sample == 0:
                s.set_path(np.asarray(ev.points, np.float64) + (0.0, 0.0, PATH_LIFT))
        elif isinstance(ev, Finished) or ev is ENDED:
            r.finished, r.preview = True, None
            if isinstance(ev, Finished):
                params = np.asarray(ev.result.sample(0), np.float32)
                keep = s.frame_index
                rounds = {"round_frames": s.motion.round_frames, "history": s.motion.history} if s.motion else {}
                s.apply_motion(MotionTrack(params, np.asarray(s.body.joints(params), np.float32), float(ev.result.fps),
                                           **rounds), follow_start=False)
                s.seek(keep)
            s.info("synthesis finished")
        s.notify(Change.ROLLOUT)

    def step_rollout(self, until: str = "step") -> list[RolloutEvent]:
        """Pull and apply (one-thread convenience)."""
        events = self.pull_rollout(until)
        for ev in events:
            self.apply_rollout_event(ev)
        return events

    def cancel_rollout(self) -> None:
        if self.rollout is not None:
            close = getattr(self.rollout.events, "close", None)
            if close is not None:
                close()
            self.rollout = None
            self.session.info("synthesis cancelled")
            self.session.notify(Change.ROLLOUT)

