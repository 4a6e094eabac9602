"""Playback of the session's motion: which frame is shown (or the start pose), playing /
paused, the playback rate and looping, and stepping by frames and by synthesis rounds:
:class:`Playback`, one part of :class:`viewer.session.Session` (``session.playback``; the
session forwards its commands and state).
"""

from __future__ import annotations

import math

from ssomotion.conventions import FPS
from viewer.changes import Change


class Playback:
    """The timeline state of a :class:`~viewer.session.Session` (``session``: its owner,
    whose motion it plays and whose observers it notifies)."""

    def __init__(self, session):
        self.session = session
        self.frame_index = 0
        self.showing = "start"  # "start" or "motion"
        self.playing = False
        self.playback_fps = float(FPS)
        self.loop = True
        self._clock = 0.0

    @property
    def motion(self):
        """The motion played: the session's (:class:`~viewer.motion.MotionTrack` or None)."""
        return self.session.motion

    def rewind(self, motion) -> None:
        """Show the first frame of ``motion`` (None: the start pose), paused, at its fps
        (the timeline part of :meth:`Session.apply_motion <viewer.session.Session.apply_motion>`)."""
        self.frame_index = 0
        self.playing = False
        self._clock = 0.0
        self.showing = "motion" if motion is not None else "start"
        if motion is not None:
            self.playback_fps = motion.fps

    @property
    def num_frames(self) -> int:
        return len(self.motion) if self.motion is not None else 0

    def seek(self, index: int) -> bool:
        """Show motion frame ``index`` (clamped to the motion)."""
        if self.motion is None:
            return False
        i = int(min(max(int(index), 0), len(self.motion) - 1))
        if i == self.frame_index and self.showing == "motion":
            return False
        self.frame_index, self.showing = i, "motion"
        self.session.notify(Change.FRAME)
        return True

    def step(self, n: int = 1) -> bool:
        """Step ``n`` frames (negative: back); wraps when looping."""
        if self.motion is None:
            return False
        self.pause()
        i = self.frame_index + int(n) if self.showing == "motion" else (0 if n >= 0 else len(self.motion) - 1)
        if self.loop:
            i %= len(self.motion)
        return self.seek(i)

    def next_round_frame(self) -> int | None:
        """First frame of the next synthesis round of the loaded motion (wrapping), or None.

        Rounds start every ``round_frames - history`` frames (the motion file's
        ``round_frames`` and ``history``, default 30 and 5: frames 0, 25, 50, ...), at the
        frame the round's body frame and maps are anchored at."""
        if self.motion is None:
            return None
        m = self.motion
        nxt = m.round_start(m.round_of(self.frame_index) + 1) if self.showing == "motion" else 0
        return nxt if nxt < len(m) else (0 if self.loop else len(m) - 1)

    def step_round(self) -> bool:
        """Jump to the start of the next round of the loaded motion."""
        i = self.next_round_frame()
        if i is None:
            return False
        self.pause()
        return self.seek(i)

    def play(self) -> bool:
        if self.motion is None:
            self.session.info("load a motion (--motion FILE.npz) to play")
            return False
        at_end = self.frame_index >= len(self.motion) - 1 and not self.loop
        if self.showing != "motion" or at_end:
            self.frame_index = 0 if at_end else self.frame_index
            self.showing = "motion"
            self.session.notify(Change.FRAME)
        self.playing, self._clock = True, 0.0
        self.session.notify(Change.PLAYBACK)
        return True

    def pause(self) -> None:
        if self.playing:
            self.playing = False
            self.session.notify(Change.PLAYBACK)

    def toggle_play(self) -> bool:
        if self.playing:
            self.pause()
            return False
        return self.play()

    def set_fps(self, fps: float) -> bool:
        if not (math.isfinite(fps) and 0.5 <= fps <= 240):
            self.session.error(f"playback fps must be in [0.5, 240], got {fps}")
            return False
        self.playback_fps = float(fps)
        self.session.notify(Change.PLAYBACK)
        return True

    def set_loop(self, loop: bool) -> None:
        self.loop = bool(loop)
        self.session.notify(Change.PLAYBACK)

    def advance(self, seconds: float) -> bool:
        """Advance playback by ``seconds`` of wall time; returns whether the frame changed."""
        if not self.playing or self.motion is None:
            return False
        self._clock += max(0.0, float(seconds))
        n = int(self._clock * self.playback_fps)
        if n == 0:
            return False
        self._clock -= n / self.playback_fps
        i, last = self.frame_index + n, len(self.motion) - 1
        if i > last:
            if self.loop:
                i %= len(self.motion)
            else:
                i = last
                self.playing = False
                self.session.notify(Change.PLAYBACK)
        return self.seek(i)

    def reset(self) -> None:
        """Pause and go back to the first frame (or the start pose without a motion)."""
        self.playing, self._clock = False, 0.0
        self.frame_index = 0
        self.showing = "motion" if self.motion is not None else "start"
        if self.session.rollout is not None:
            self.session.rollout.preview = None
        self.session.info("reset")
        self.session.notify(Change.PLAYBACK, Change.FRAME, Change.ROLLOUT)
