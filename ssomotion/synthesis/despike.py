"""Frames where a foot jumps, rebuilt from their neighbours (*ours*).

A sampled round can hold a frame whose legs are thrown somewhere else and back: on the
shipped model, in the gate rooms, a walk's ankle moved 0.26 m in one frame and 0.23 m back
(7.8 m/s at a 0.8 m/s pelvis), a sit round's first frame both feet 0.45 m (14.8 m/s). No
foot does that; the gate ``foot_speed_max`` (:data:`~ssomotion.data.checks.FOOT_SPEED_BOUND`,
7 m/s) fails on it, and a person sees a leg flicker.

:func:`despike` finds each step between two frames where a foot joint (ankles, toe bases)
moves faster than :attr:`DespikeConfig.max_foot_speed` and rebuilds the frame of the two
that is off its neighbours' line (the larger second difference of the foot joints) from the
good frames either side of it: joint rotations by slerp, the translation linearly. Where
that is not enough (a jump rather than a flicker), the rebuilt stretch grows a frame at a
time, so the jump is spread over more frames. Frames marked fixed (the start pose) are never
rebuilt, nor are the first and last frames of the motion (there is no good frame beyond
them to interpolate towards). Feet that move fast for frames on end (legs swung up onto a
bed) are not a spike and are left alone, and a rebuilt stretch that does not make the
fastest step around it slower is put back. A motion without a spike comes back unchanged,
bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ssomotion.body.rotations import slerp_axis_angle
from ssomotion.conventions import FOOT_JOINTS, FPS, NUM_BODY_JOINTS, POSE_DIM
from ssomotion.data.checks import foot_speed
from ssomotion.synthesis.footlock import runs


@dataclass(frozen=True)
class DespikeConfig:
    """Foot-spike repair settings (ours).

    Attributes:
        max_foot_speed: a step between frames faster than this (m/s, any foot joint) can be
            a spike (see ``kink``). Below the gate's 7 m/s by a margin; synthetic walks swing
            at up to 5.4.
        max_frames: the longest stretch rebuilt in one place (frames); a step still too fast
            with a stretch this long is left as it is.
        kink: a fast step starts a stretch only where the feet turn sharply there: the
            larger second difference of its two frames (times fps) at least this share of
            the step's speed (a flicker: about 2, a jump: 1; the gate rooms' spikes 1.5-2.3;
            a leg swinging at 2.4 Hz, its foot at 7.7 m/s mid-swing: under 0.5, left alone).
        fps: frames per second of the motions.
    """

    max_foot_speed: float = 6.0
    max_frames: int = 6
    kink: float = 0.9
    fps: int = FPS


def _feet_and_speed(body, params: np.ndarray, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """``(N, 4, 3)`` foot joints of ``params (N, 69)`` by forward kinematics and ``(N-1,)``
    the fastest of them per step (m/s, :func:`~ssomotion.data.checks.foot_speed`)."""
    with torch.no_grad():
        j = body.joints(torch.as_tensor(np.asarray(params, np.float32))).numpy().astype(np.float64)
    return j[:, list(FOOT_JOINTS)], foot_speed(j, fps).max(-1)


def _stretches(bad: np.ndarray) -> list[tuple[int, int]]:
    """``[(first, last)]`` frames of each run of ``bad`` frames."""
    return [(s, e - 1) for s, e, v in runs(bad.astype(np.int64)) if v == 1]


def _rebuild(params: np.ndarray, bad: np.ndarray) -> np.ndarray:
    """``params (N, 69)`` with each run of ``bad`` frames interpolated between the good frames
    either side of it (every run has both)."""
    out = params.copy()
    for a, b in _stretches(bad):
        lo, hi = a - 1, b + 1
        w = (np.arange(a, b + 1) - lo) / (hi - lo)
        ra = torch.as_tensor(params[lo, :POSE_DIM].reshape(1, NUM_BODY_JOINTS, 3))
        rb = torch.as_tensor(params[hi, :POSE_DIM].reshape(1, NUM_BODY_JOINTS, 3))
        rot = slerp_axis_angle(ra.expand(len(w), -1, -1), rb.expand(len(w), -1, -1),
                               torch.as_tensor(w)[:, None].expand(-1, NUM_BODY_JOINTS))
        out[a:b + 1, :POSE_DIM] = rot.reshape(len(w), POSE_DIM).numpy()
        out[a:b + 1, POSE_DIM:] = (1 - w)[:, None] * params[lo, POSE_DIM:] + w[:, None] * params[hi, POSE_DIM:]
    return out


def despike(body, params: np.ndarray, config: DespikeConfig = DespikeConfig(),
            fixed: np.ndarray | None = None) -> np.ndarray:
    """``params (N, 69)`` (axis-angle, m) with its foot spikes rebuilt (module docstring).

    ``fixed (N,) bool``: frames never rebuilt (default: none). Returns a new float64 array."""
    params = np.asarray(params, np.float64)
    n = len(params)
    frozen = np.zeros(n, bool) if fixed is None else np.asarray(fixed, bool).copy()
    frozen[[0, n - 1] if n else []] = True  # a stretch needs a good frame on each side
    bad = np.zeros(n, bool)
    out = params
    for _ in range(4 * config.max_frames):
        feet, speed = _feet_and_speed(body, out, config.fps)
        fast = np.flatnonzero(speed > config.max_foot_speed)
        grown = False
        second = np.zeros(n)
        second[1:-1] = np.linalg.norm(feet[2:] - 2 * feet[1:-1] + feet[:-2], axis=-1).max(-1)
        before = bad.copy()
        for t in fast:  # the step t -> t + 1
            if (bad[max(t - 1, 0):t + 3] != before[max(t - 1, 0):t + 3]).any():
                continue  # next to a frame marked in this pass: judged again once it is rebuilt
            if not bad[t] and not bad[t + 1] and max(second[t], second[t + 1]) * config.fps < config.kink * speed[t]:
                continue  # the feet move this fast for frames on end: not a spike
            pick = [f for f in (t, t + 1) if not bad[f] and not frozen[f]]
            if len(pick) == 2:
                pick = [max(pick, key=lambda f: second[f])]
            elif not pick:  # both rebuilt or fixed: widen the stretch outwards
                pick = [f for f in (t - 1, t + 2) if 0 <= f < n and not bad[f] and not frozen[f]]
            for f in pick[:1]:
                run = _run_length(bad, f)
                if run <= config.max_frames:
                    bad[f] = True
                    grown = True
        if not grown:
            break
        out = _rebuild(params, bad)
    return _keep_improvements(body, params, out, bad, config.fps)


def _keep_improvements(body, params: np.ndarray, out: np.ndarray, bad: np.ndarray, fps: float) -> np.ndarray:
    """``out`` with each rebuilt run that did not lower the fastest foot step around it
    put back as it was in ``params``."""
    if not bad.any():
        return out
    before, after = (_feet_and_speed(body, p, fps)[1] for p in (params, out))
    out = out.copy()
    for a, b in _stretches(bad):  # the steps a-1 -> a ... b -> b+1
        if after[a - 1:b + 1].max() >= before[a - 1:b + 1].max():
            out[a:b + 1] = params[a:b + 1]
    return out


def _run_length(bad: np.ndarray, f: int) -> int:
    """The length of the run of ``bad`` frames that frame ``f`` would join (``f`` included)."""
    lo = f
    while lo > 0 and bad[lo - 1]:
        lo -= 1
    hi = f
    while hi + 1 < len(bad) and bad[hi + 1]:
        hi += 1
    return hi - lo + 1


__all__ = ["DespikeConfig", "despike"]
