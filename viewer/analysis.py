"""Penetration analysis of the motion the session shows: its penetration profile (every
frame, the furniture and the floor apart; computed on first use or on a worker thread and
cached), the worst frame, and the measure's kind and note: :class:`PenetrationAnalysis`, one
part of :class:`viewer.session.Session` (``session.analysis``; the session forwards its
commands and state). :mod:`viewer.penetration` holds the measure adapters it uses.
"""

from __future__ import annotations

from typing import Any, Callable

from ssomotion.penetration import CHANNELS, PenetrationMeasure, PenetrationProfile, motion_penetration
from viewer.changes import Cancelled
from viewer.motion import MotionTrack


class PenetrationAnalysis:
    """The penetration of a :class:`~viewer.session.Session`'s motion in its scene
    (``session``: its owner, whose motion, body and status it uses).

    Attributes:
        measure: the scene's penetration measure (set with the scene), or None.
    """

    def __init__(self, session):
        self.session = session
        self.measure: PenetrationMeasure | None = None
        self._profile_cache: tuple[Any, PenetrationProfile] | None = None

    @property
    def motion(self) -> MotionTrack | None:
        """The motion analysed by default: the session's."""
        return self.session.motion

    @property
    def body(self):
        """The session's body poser."""
        return self.session.body

    @property
    def penetration_kind(self) -> str:
        """How the measure finds depth into furniture (``"mesh distance"``, ``"SSO voxels"``), or ``"none"``."""
        return self.measure.kind if self.measure is not None else "none"

    @property
    def penetration_note(self) -> str:
        """The measure's remark (``"no floor found; floor penetration off"``), or ""."""
        return self.measure.note if self.measure is not None else ""

    def noted(self, text: str) -> str:
        """``text`` with the measure's note appended (``"...; no floor found; floor penetration off"``)."""
        return f"{text}; {self.penetration_note}" if self.penetration_note else text

    def _profile_key(self, motion: MotionTrack | None = None) -> tuple | None:
        """What a penetration profile depends on (the objects themselves: compared by ``is``)."""
        motion = motion if motion is not None else self.motion
        if motion is None or self.measure is None:
            return None
        return (motion, self.measure, self.body)

    def _profile_cached(self, key: tuple) -> PenetrationProfile | None:
        c = self._profile_cache
        if c is not None and len(c[0]) == len(key) and all(a is b for a, b in zip(c[0], key)):
            return c[1]
        return None

    def compute_penetration_profile(self, motion: MotionTrack | None = None,
                                    cancelled: Callable[[], bool] | None = None) -> PenetrationProfile | None:
        """Penetration of every frame of ``motion`` (default: the loaded one) in the current
        scene, the furniture and the floor apart, without storing it (worker-safe; raises
        :class:`Cancelled`)."""
        motion = motion if motion is not None else self.motion
        if motion is None or self.measure is None:
            return None
        profile = motion_penetration(motion.params, self.body, self.measure, cancelled=cancelled)
        if profile is None:
            raise Cancelled()
        return profile

    def set_penetration_profile(self, motion: MotionTrack, profile: PenetrationProfile | None) -> None:
        """Store a profile computed for ``motion`` (e.g. on a worker thread)."""
        key = self._profile_key(motion)
        if profile is not None and key is not None and len(profile) == len(motion):
            self._profile_cache = (key, profile)

    @property
    def penetration(self) -> PenetrationProfile | None:
        """Penetration of every frame of the loaded motion in this scene
        (:class:`ssomotion.penetration.PenetrationProfile`: ``objects`` and ``floor``
        channels; computed on first use and cached; None without a motion)."""
        key = self._profile_key()
        if key is None:
            return None
        profile = self._profile_cached(key)
        if profile is None:
            profile = self.compute_penetration_profile()
            self._profile_cache = (key, profile)
        return profile

    def seek_worst_penetration(self, channel: str | None = None) -> bool:
        """Show the frame of the loaded motion that penetrates the scene deepest: in
        ``channel`` (``"objects"``: furniture and walls, ``"floor"``) or in either (None)."""
        if channel is not None and channel not in CHANNELS:
            self.session.error(f"penetration channel must be one of {', '.join(CHANNELS)}, got {channel!r}")
            return False
        p = self.penetration
        if p is None:
            self.session.info("load a motion first")
            return False
        if channel == "floor" and p.note:
            self.session.info(p.note)
            return False
        chan = p if channel is None else p.channel(channel)
        if chan.worst < 0:
            self.session.info("no " + ("" if channel is None else f"{chan.title} ") + "penetration in the motion")
            return False
        self.session.pause()
        self.session.seek(chan.worst)
        # "worst penetration: furniture: frame 6, ...; floor: frame 6 clean" / "worst floor: frame 12, ..."
        self.session.info(f"worst penetration: {p.describe(p.worst)}" if channel is None else f"worst {chan.describe()}")
        return True
