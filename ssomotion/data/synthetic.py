"""Procedural motions (seeded, ``source = 'synthetic'``): walking, sitting down / standing up,
lying down / getting up, posed on the body model by world-space goals and leg IK.

Walking (:func:`walk`): footsteps are laid along a path (random turns, or a given polyline
such as an A* path), with starting and stopping steps; each foot is planted flat, rolls over
its heel after heel strike and over its toe-base joint before toe off, and swings on a lifted
minimum-jerk arc. The pelvis follows the centre of support (double-support midpoints,
sway towards the stance foot, vertical bob, pelvic rotation and list) and is lowered where
the legs would not reach. Two-bone IK puts every ankle exactly on its target, so stance
feet do not slide. Arms swing against the legs; the thorax counter-rotates; the head stays
level.

Sitting (:func:`sit_down`): from standing in front of a seat with the feet planted, the
pelvis travels back and down onto the seat while the trunk leans forward and comes back
upright; the feet stay planted (IK). Lying (:func:`lie_down`): sit on the edge of the
surface, lift the legs, turn and lie back onto it. Standing up and getting up are the same
motions of fresh random draws played backwards (:func:`stand_up`, :func:`get_up`).

Canonical layouts: a sit ends with the pelvis at ``(0, 0, seat_height + sit_offset)`` facing
+y (the seat's front is +y); a lie starts facing +y in front of the surface edge (the line
y = 0; the surface is y < 0) and ends lying on the back with the head towards +x or -x.
Variation: speed, step timing, step width, toe-out, posture (lean, head), arm swing and
carriage, timing of every phase.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.interpolate import PchipInterpolator
from scipy.ndimage import gaussian_filter1d, maximum_filter1d

from ssomotion.body.heading import heading_of
from ssomotion.body.motion import Motion
from ssomotion.data import rotations as rot
from ssomotion.data.posing import (
    SIDES,
    BodyGeometry,
    J,
    chain_globals,
    forward_xy,
    hip_positions,
    leg_ik,
    motion_from_globals,
    params_from_globals,
    ramp,
    right_xy,
    smooth_step,
    upright,
)

from ssomotion.conventions import FPS, NUM_BODY_JOINTS, POSE_DIM, TRANSL  # noqa: E402

SOURCE = "synthetic"
DEG = np.pi / 180.0
#: Lift (m per unit sine of the toe-roll angle) that keeps the skin under a bent toe base
#: above the floor.
TOE_SAG = 0.035
#: How far the buttocks reach behind the pelvis joint while sitting down (m): the pelvis does
#: not go below seat level while it is within this distance of the seat's front edge.
BUTTOCK_DEPTH = 0.2


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _pchip(t_keys, values, t):
    """Shape-preserving interpolation of ``values (K, ...)`` at times ``t`` (held outside)."""
    t_keys = np.asarray(t_keys, dtype=np.float64)
    order = np.argsort(t_keys, kind="stable")
    t_keys, values = t_keys[order], np.asarray(values, dtype=np.float64)[order]
    keep = np.concatenate([[True], np.diff(t_keys) > 1e-6])
    t_keys, values = t_keys[keep], values[keep]
    if len(t_keys) == 1:
        return np.broadcast_to(values[0], (len(t),) + values.shape[1:]).copy()
    return PchipInterpolator(t_keys, values, axis=0, extrapolate=False)(np.clip(t, t_keys[0], t_keys[-1]))


# =========================================================================== style
@dataclass(frozen=True)
class Style:
    """Posture and carriage of one performance (angles in radians, lengths in metres)."""

    lean: float  # trunk forward lean
    head_pitch: float  # head pitched down
    arm_down: float  # arm lowering from the T-pose (about 72-80 degrees: arms by the sides)
    elbow: float  # resting elbow flexion
    arm_swing: float  # walking shoulder swing amplitude
    knee_out: float  # knees turned out from the feet
    toe_out: float  # feet turned out
    step_width: float  # half distance between the feet
    breathe: float  # amplitude of the trunk's breathing sway

    @classmethod
    def sample(cls, rng: np.random.Generator) -> "Style":
        return cls(
            lean=_u(rng, 0.0, 8.0) * DEG, head_pitch=_u(rng, -4.0, 12.0) * DEG, arm_down=_u(rng, 72.0, 80.0) * DEG,
            elbow=_u(rng, 8.0, 30.0) * DEG, arm_swing=_u(rng, 8.0, 26.0) * DEG, knee_out=_u(rng, 0.0, 10.0) * DEG,
            toe_out=_u(rng, 2.0, 10.0) * DEG, step_width=_u(rng, 0.075, 0.11), breathe=_u(rng, 0.3, 1.2) * DEG,
        )  # fmt: skip


def _arm_locals(style: Style, swing_l: np.ndarray, swing_r: np.ndarray, elbow_extra_l=0.0, elbow_extra_r=0.0,
                raise_l=0.0, raise_r=0.0) -> dict[str, np.ndarray]:  # fmt: skip
    """Shoulder and elbow local rotations: arms lowered by ``arm_down`` (less ``raise``),
    swung about the lateral axis (negative = forward), elbows flexed."""
    out = {}
    for side, swing, extra, up in (("left", swing_l, elbow_extra_l, raise_l), ("right", swing_r, elbow_extra_r, raise_r)):
        s = 1.0 if side == "left" else -1.0
        lower = rot.rot_axis("z", -s * (style.arm_down - np.asarray(up)))
        out[f"{side}_shoulder"] = rot.rot_axis("x", np.asarray(swing)) @ lower
        out[f"{side}_elbow"] = rot.rot_axis("y", -s * (style.elbow + np.asarray(extra)))
    return out


def _spine_locals(lean: np.ndarray, twist: np.ndarray | float = 0.0, tilt: np.ndarray | float = 0.0) -> dict[str, np.ndarray]:
    """Spine local rotations sharing a forward ``lean``, an axial ``twist`` and a sideways
    ``tilt`` evenly over the three spine joints."""
    r = rot.rot_axis("y", np.asarray(twist) / 3.0) @ rot.rot_axis("x", np.asarray(lean) / 3.0) @ rot.rot_axis("z", np.asarray(tilt) / 3.0)
    return {"spine1": r, "spine2": r, "spine3": r}


def _finish_head(g: np.ndarray, head_yaw: np.ndarray, head_pitch: np.ndarray) -> np.ndarray:
    """Level the head (world yaw and pitch) and set the neck halfway between thorax and head."""
    head = upright(head_yaw) @ rot.rot_axis("x", head_pitch)
    g[:, J["head"]] = head
    g[:, J["neck"]] = rot.slerp(g[:, J["spine3"]], head, 0.5)
    return g


def _limit_reach(geom: BodyGeometry, pelvis: np.ndarray, g0: np.ndarray, ankles: dict[str, np.ndarray], margin: float = 0.004,
                 floor_z: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
    """The pelvis lowered (smoothly) wherever a leg could not reach its ankle target;
    ``floor_z (T,)`` optionally bounds how low it may go."""
    pelvis = pelvis.copy()
    reach = geom.leg_reach - margin
    for _ in range(3):
        hips = hip_positions(geom, g0, pelvis)
        limit = np.full(len(pelvis), np.inf)
        for side in SIDES:
            d_xy = np.linalg.norm(ankles[side][:, :2] - hips[side][:, :2], axis=1)
            dz = np.sqrt(np.maximum(reach**2 - d_xy**2, 0.0))
            limit = np.minimum(limit, ankles[side][:, 2] + dz - (hips[side][:, 2] - pelvis[:, 2]))
        excess = np.maximum(pelvis[:, 2] - limit, 0.0)
        if excess.max() < 1e-4:
            break
        excess = gaussian_filter1d(maximum_filter1d(excess, size=9), sigma=2.0) * 1.02 + 1e-4 * (excess > 0)
        pelvis[:, 2] -= excess
        if floor_z is not None:
            pelvis[:, 2] = np.maximum(pelvis[:, 2], floor_z)
    return pelvis


# =========================================================================== feet
@dataclass(frozen=True)
class Plant:
    """One foot planted: the flat ankle's ``xy`` and foot ``yaw``; planted from ``down`` to
    ``up`` seconds (``-inf`` / ``inf``: standing from the start / to the end)."""

    side: str
    xy: np.ndarray
    yaw: float
    down: float
    up: float


def _flat_ankle(geom: BodyGeometry, xy: np.ndarray) -> np.ndarray:
    return np.array([xy[0], xy[1], geom.ankle_height])


def _rocked(geom: BodyGeometry, xy, yaw, pitch: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ankle positions ``(T, 3)`` and foot rotations ``(T, 3, 3)`` of a planted foot pitched
    by ``pitch (T,)``: negative (toes up) rolls about the heel, positive (heel up) about the
    toe-base joint."""
    base = upright(yaw)
    a0 = _flat_ankle(geom, xy)
    pitch = np.asarray(pitch, dtype=np.float64)
    r = rot.rot_axis("x", pitch)  # (T, 3, 3)
    pivot = np.where(pitch[:, None] < 0, geom.heel, geom.ball)  # (T, 3) rest offsets from the ankle
    # ankle = pivot_world + base R (-pivot_rest)
    ankle = a0 + pivot @ base.T + np.einsum("ij,tjk,tk->ti", base, r, -pivot)
    # the skin under the bent toe base sags below the sole (linear blend skinning): lift a little
    ankle[:, 2] += TOE_SAG * np.sin(np.maximum(pitch, 0.0))
    return ankle, base @ r


def foot_track(geom: BodyGeometry, plants: list[Plant], t: np.ndarray, heel_roll: float, toe_roll: float,
               clearance: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """Ankle positions ``(T, 3)``, foot rotations ``(T, 3, 3)`` and toe-base pitch ``(T,)``
    of one foot through its ``plants`` (time-ordered, one side).

    Stance: flat, with a heel roll (toes up ``heel_roll`` at heel strike, easing to flat over
    0.12 s) and a toe roll (heel rising to ``toe_roll`` over the last 0.22 s before toe off;
    the toes stay flat). Swing: minimum-jerk travel between the toe-off and heel-strike
    poses, lifted by ``clearance`` at mid-swing and never letting heel or toe below the floor.
    """
    n = len(t)
    ankle, foot, toe = np.zeros((n, 3)), np.zeros((n, 3, 3)), np.zeros(n)
    done = np.zeros(n, dtype=bool)
    for p in plants:
        m = (t >= p.down) & (t <= p.up)
        pitch = np.zeros(n)
        if np.isfinite(p.down):
            pitch -= heel_roll * (1.0 - smooth_step((t - p.down) / 0.12))
        if np.isfinite(p.up):
            pitch += toe_roll * smooth_step((t - (p.up - 0.22)) / 0.22)
        a, f = _rocked(geom, p.xy, p.yaw, pitch)
        ankle[m], foot[m], toe[m] = a[m], f[m], np.maximum(pitch[m], 0.0)
        done |= m
    for k in range(len(plants) - 1):
        p, q = plants[k], plants[k + 1]
        m = (t > p.up) & (t < q.down)
        if not m.any():
            continue
        s = (t[m] - p.up) / (q.down - p.up)
        e = smooth_step(s)
        a0, f0 = _rocked(geom, p.xy, p.yaw, np.array([toe_roll]))
        a1, f1 = _rocked(geom, q.xy, q.yaw, np.array([-heel_roll]))
        yaw = p.yaw + e * np.angle(np.exp(1j * (q.yaw - p.yaw)))
        pitch = toe_roll + (-heel_roll - toe_roll) * smooth_step(s * 1.25)
        pos = a0[0] + e[:, None] * (a1[0] - a0[0])
        pos[:, 2] += clearance * np.sin(np.pi * s) ** 1.5
        fr = upright(yaw) @ rot.rot_axis("x", pitch)
        # keep heel, toe base and toe tip above the floor
        low = np.min([pos[:, 2] + np.einsum("tij,j->ti", fr, off)[:, 2] for off in (geom.heel, geom.toe)], axis=0)
        pos[:, 2] += np.maximum(0.004 - low, 0.0) * np.sin(np.pi * s) ** 0.5
        ankle[m], foot[m], toe[m] = pos, fr, np.maximum(toe_roll * (1 - smooth_step(s * 3.0)), 0.0)
        done |= m
    if not done.all():
        raise RuntimeError("foot_track: plants do not cover the time range")
    return ankle, foot, toe


# =========================================================================== walking
@dataclass(frozen=True)
class Gait:
    """Walking parameters: cruise ``speed`` (m/s), ``step_time`` (s), ``bob`` and ``drop``
    (pelvis, m), ``pelvis_rot`` / ``pelvis_list`` (rad), ``clearance`` (m), ``heel_roll`` /
    ``toe_roll`` (rad), standing ``hold`` before and after (s)."""

    speed: float
    step_time: float
    bob: float
    drop: float
    pelvis_rot: float
    pelvis_list: float
    clearance: float
    heel_roll: float
    toe_roll: float
    hold: tuple[float, float]

    @classmethod
    def sample(cls, rng: np.random.Generator, speed: float | None = None) -> "Gait":
        v = speed if speed is not None else _u(rng, 0.7, 1.1)
        cadence = 1.55 + 0.45 * (v - 0.7) / 0.4 + _u(rng, -0.08, 0.08)  # steps per second
        return cls(
            speed=v, step_time=1.0 / cadence, bob=_u(rng, 0.01, 0.02), drop=_u(rng, 0.0, 0.012),
            pelvis_rot=_u(rng, 2.0, 6.0) * DEG, pelvis_list=_u(rng, 1.5, 4.0) * DEG, clearance=_u(rng, 0.03, 0.06),
            heel_roll=_u(rng, 8.0, 16.0) * DEG, toe_roll=_u(rng, 16.0, 28.0) * DEG, hold=(_u(rng, 0.2, 0.8), _u(rng, 0.2, 0.8)),
        )  # fmt: skip


def random_path(rng: np.random.Generator, length: float, max_turn_deg: float = 120.0) -> np.ndarray:
    """``(N, 2)`` a smooth random path from the origin, starting towards +y, ``length`` m
    long, turning up to ``max_turn_deg`` in total."""
    s = np.linspace(0.0, length, 200)
    n_bends = int(rng.integers(0, 3))
    heading = np.zeros_like(s)
    for _ in range(n_bends):
        centre, width = _u(rng, 0.2, 0.9) * length, _u(rng, 0.8, 2.5)
        heading += _u(rng, -1, 1) * max_turn_deg * DEG / max(n_bends, 1) * smooth_step((s - centre + width / 2) / width)
    step = np.diff(s, prepend=0.0)
    xy = np.cumsum(forward_xy(heading) * step[:, None], axis=0)
    return xy


def _arc(path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(seg)]), seg


def _on_path(path: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points ``(K, 2)`` and headings ``(K,)`` at arc lengths ``s`` along the polyline
    (headings smoothed over about 0.3 m)."""
    arc, _ = _arc(path)
    pts = np.stack([np.interp(s, arc, path[:, 0]), np.interp(s, arc, path[:, 1])], axis=-1)
    d = np.gradient(path, axis=0)
    yaw = np.unwrap(heading_of(d))
    sigma = max(1.0, 0.3 / max(arc[-1] / len(arc), 1e-6))
    yaw = gaussian_filter1d(yaw, sigma, mode="nearest")
    return pts, np.interp(s, arc, yaw)


def plan_steps(path: np.ndarray, gait: Gait, style: Style, rng: np.random.Generator, max_steps: int | None = None) -> tuple[list[Plant], float]:
    """Footsteps along ``path (N, 2)`` from standing to standing; returns the plants (both
    feet, time-ordered per foot) and the end time (s)."""
    arc, _ = _arc(path)
    length_total = arc[-1]
    stride_l = gait.speed * gait.step_time
    lengths = [0.55 * stride_l, 0.85 * stride_l]
    while sum(lengths) + 1.75 * stride_l < length_total and (max_steps is None or len(lengths) + 2 < max_steps):
        lengths.append(stride_l * _u(rng, 0.95, 1.05))
    lengths += [0.7 * stride_l, 0.0]  # slow down, bring the feet together
    centre_s = np.minimum(np.cumsum([0.0] + lengths), length_total)
    pts, yaws = _on_path(path, centre_s)
    first = "right" if rng.random() < 0.5 else "left"
    sides = [first if k % 2 == 0 else _other(first) for k in range(len(lengths))]
    start = {s: _placed(style, s, pts[0], yaws[0]) for s in SIDES}
    steps = [(side, *_placed(style, side, pts[k], yaws[k])) for k, side in enumerate(sides, start=1)]
    return _schedule(start, steps, gait)


def _other(side: str) -> str:
    return "left" if side == "right" else "right"


def _placed(style: Style, side: str, centre: np.ndarray, yaw: float) -> tuple[np.ndarray, float]:
    """Where foot ``side`` stands, ankle ``xy (2,)`` and foot yaw, for a body standing at
    ``centre`` facing ``yaw``: ``step_width`` to its side, toes turned out ``toe_out``."""
    sgn = 1.0 if side == "right" else -1.0
    return centre + sgn * style.step_width * right_xy(yaw), float(yaw - sgn * style.toe_out)


def _schedule(start: dict[str, tuple[np.ndarray, float]], steps: list[tuple[str, np.ndarray, float]],
              gait: Gait) -> tuple[list[Plant], float]:  # fmt: skip
    """The plants of a stepping sequence: both feet planted at ``start[side] = (xy, yaw)``,
    then each of ``steps = [(side, xy, yaw), ...]`` in turn, one ``gait.step_time`` apart
    (double support after each heel strike, the first swing a little slower, the last a
    little quicker), ending with ``gait.hold[1]`` s standing; returns the plants and the end
    time (s)."""
    t0 = gait.hold[0]
    ds = 0.24 * gait.step_time  # double support after each heel strike
    swing = gait.step_time - ds
    plants: dict[str, list[Plant]] = {s: [Plant(s, np.asarray(start[s][0], float), float(start[s][1]), -np.inf, np.inf)]
                                      for s in SIDES}  # fmt: skip
    lift = t0
    for k, (side, xy, yaw) in enumerate(steps, start=1):
        dur = swing * (1.15 if k == 1 else 0.9 if k == len(steps) else 1.0)
        land = lift + dur
        prev = plants[side][-1]
        plants[side][-1] = replace(prev, up=lift)
        plants[side].append(Plant(side, np.asarray(xy, float), float(yaw), land, np.inf))
        lift = land + ds
    end = lift - ds + 0.25 + gait.hold[1]
    return plants["left"] + plants["right"], end


def _support_keys(plants: list[Plant], gait: Gait, geom: BodyGeometry, end: float, sway: float):
    """Pelvis key times, positions ``(K, 3)`` and headings ``(K,)`` from the footsteps:
    standing holds at both ends, the midpoint of the feet in every double support (low, the
    pelvis turned towards the trailing side), and in every single support a point level with
    the stance foot, ``sway`` m from the midline towards it (high)."""
    by_side = {s: [p for p in plants if p.side == s] for s in SIDES}
    h = geom.pelvis_height - gait.drop
    stand_h = geom.pelvis_height - 0.3 * gait.drop

    def planted(side, time):
        return next(p for p in by_side[side] if p.down <= time <= p.up)

    def centre(time):
        a, b = planted("left", time), planted("right", time)
        return 0.5 * (a.xy + b.xy), float(np.angle(np.exp(1j * a.yaw) + np.exp(1j * b.yaw)))

    keys: list[tuple[float, list[float], float]] = []
    c, y = centre(0.0)
    start = min(p.up for p in plants)
    keys += [(0.0, [*c, stand_h], y), (max(start - 0.25, 0.05), [*c, stand_h], y)]
    swings = sorted([q for q in plants if np.isfinite(q.down)], key=lambda q: q.down)
    for k, q in enumerate(swings):
        prev = next(p for p in by_side[q.side] if p.up < q.down and p.up == max(r.up for r in by_side[q.side] if r.up < q.down))
        t_mid = 0.5 * (prev.up + q.down)
        stance = planted("left" if q.side == "right" else "right", t_mid)
        c, y = centre(prev.up - 1e-6)
        r = right_xy(y)
        lateral = float(np.dot(c - stance.xy, r))
        mid = stance.xy + lateral * r - sway * np.sign(lateral) * r
        keys.append((t_mid, [*mid, h + gait.bob], y))
        last = k == len(swings) - 1
        c, y = centre(q.down + 1e-6)
        turn = 0.0 if last else (1.0 if q.side == "right" else -1.0) * gait.pelvis_rot
        keys.append((q.down + 0.12 * gait.step_time, [*c, stand_h if last else h - gait.bob], y + turn))
    c, y = centre(end)
    keys += [(end - 0.5 * gait.hold[1], [*c, stand_h], y), (end, [*c, stand_h], y)]
    t_keys = np.array([k[0] for k in keys])
    return t_keys, np.array([k[1] for k in keys]), np.unwrap(np.array([k[2] for k in keys]))


def walk(rng: np.random.Generator, geom: BodyGeometry, path: np.ndarray | None = None, gait: Gait | None = None,
         style: Style | None = None, max_steps: int | None = None) -> Motion:  # fmt: skip
    """A walk from standing to standing along ``path (N, 2)`` (default: a random path of
    2-7 m with turns), labelled ``walk``; world frame: the path's own coordinates."""
    gait = gait or Gait.sample(rng)
    style = style or Style.sample(rng)
    path = random_path(rng, _u(rng, 2.0, 7.0)) if path is None else np.asarray(path, dtype=np.float64)
    plants, end = plan_steps(path, gait, style, rng, max_steps)
    g, pelvis = _stepping(rng, geom, gait, style, plants, end)
    return motion_from_globals(geom, g, pelvis, "walk", f"{SOURCE}:walk")


def _stepping(rng: np.random.Generator, geom: BodyGeometry, gait: Gait, style: Style, plants: list[Plant],
              end: float) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Joint world rotations ``(T, 22, 3, 3)`` and pelvis ``(T, 3)`` of a body stepping
    through ``plants`` until ``end`` s: the feet on their tracks, the pelvis over the centre
    of support, legs by IK, arms swinging against the legs, head level."""
    t = np.arange(int(np.ceil(end * FPS)) + 1) / FPS
    feet = {s: foot_track(geom, [p for p in plants if p.side == s], t, gait.heel_roll, gait.toe_roll, gait.clearance) for s in SIDES}
    tk, pk, yk = _support_keys(plants, gait, geom, t[-1], sway=_u(rng, 0.02, 0.035))
    pelvis = _pchip(tk, pk, t)
    heading = _pchip(tk, yk, t)
    base_heading = gaussian_filter1d(heading, 6.0, mode="nearest")
    # pelvic list: the swing side drops; gait phase from the feet heights
    lift = {s: np.clip((feet[s][0][:, 2] - geom.ankle_height) / 0.05, 0.0, 1.0) for s in SIDES}
    roll = gait.pelvis_list * (lift["right"] - lift["left"])
    g0 = upright(heading) @ rot.rot_axis("x", style.lean * 0.6 + 0.02 * gait.speed) @ rot.rot_axis("z", gaussian_filter1d(roll, 1.5))
    ankles = {s: feet[s][0] for s in SIDES}
    pelvis = _limit_reach(geom, pelvis, g0, ankles)
    hips = hip_positions(geom, g0, pelvis)
    fixed = {}
    for s in SIDES:
        sgn = 1.0 if s == "left" else -1.0
        knee_dir = np.concatenate([forward_xy(_foot_yaw(feet[s][1]) + sgn * style.knee_out), np.zeros((len(t), 1))], axis=1)
        thigh, shin = leg_ik(geom, s, hips[s], feet[s][0], knee_dir)
        fixed[f"{s}_hip"], fixed[f"{s}_knee"], fixed[f"{s}_ankle"] = thigh, shin, feet[s][1]
        fixed[f"{s}_foot"] = feet[s][1] @ rot.rot_axis("x", -feet[s][2])
    # arms swing against the legs: from the ankles' fore-aft offsets in the body frame
    fwd = np.concatenate([forward_xy(base_heading), np.zeros((len(t), 1))], axis=1)
    lead = {s: np.einsum("ti,ti->t", feet[s][0] - pelvis, fwd) for s in SIDES}
    amp = style.arm_swing * np.clip(gait.speed / 0.9, 0.6, 1.3)
    swing = {s: np.clip(lead[s] / 0.3, -1.2, 1.2) * amp for s in SIDES}  # leg ahead -> same-side arm back (+)
    arms = _arm_locals(style, swing["left"], swing["right"], np.maximum(-swing["right"], 0) * 0.6, np.maximum(-swing["left"], 0) * 0.6)
    twist = -0.7 * (heading - base_heading)
    local = {**_spine_locals(np.full(len(t), style.lean * 0.4), twist), **arms}
    g = chain_globals(g0, local, fixed)
    g = _finish_head(g, base_heading, np.full(len(t), style.head_pitch))
    return g, pelvis


def _foot_yaw(foot_rot: np.ndarray) -> np.ndarray:
    """Heading (T,) of the foot rotations' front (+z rest) axis."""
    return heading_of(foot_rot[:, :, 2])


# =========================================================================== sitting
@dataclass(frozen=True)
class SitInfo:
    """Where a sit ends: the pelvis ``target (3,)`` (canonical frame), the first frame at
    which the pelvis is within 1 cm of it (``contact``), the seat height and the feet."""

    target: np.ndarray
    contact: int
    seat_height: float
    feet: np.ndarray


def seat_front_for(seat_height: float) -> float:
    """Distance (m) from the seated pelvis to the seat's front edge that leaves room for the
    thighs: 0.25 m on seats up to 0.45 m; on higher seats the thighs slope down to the knees,
    so the body perches nearer the front edge (0.1 m at 0.55 m, 0.06 m from 0.57 m up)."""
    return float(np.clip(0.25 - 1.5 * (seat_height - 0.45), 0.06, 0.25))


def _seated_feet(geom: BodyGeometry, seat_height: float, rng: np.random.Generator, style: Style) -> tuple[float, float]:
    """Forward distance of the ankles from the seated pelvis and their half spacing."""
    hip_z = seat_height + geom.sit_offset - 0.07
    shin = geom.ankle_height + np.linalg.norm(geom.joints[J["left_ankle"]] - geom.joints[J["left_knee"]])
    drop = hip_z - shin  # thigh drop from hip to knee for a vertical shin
    thigh = np.linalg.norm(geom.joints[J["left_knee"]] - geom.joints[J["left_hip"]])
    forward = np.sqrt(max(thigh**2 - max(drop, 0.0) ** 2, 0.05)) + max(-drop, 0.0) * 0.8 + _u(rng, -0.03, 0.08)
    return float(forward), float(style.step_width + _u(rng, 0.0, 0.06))


@dataclass(frozen=True)
class SitApproach:
    """Where a sit starts when the body first steps to the seat, in the sit's canonical
    frame (seated pelvis at the origin, the seat's front +y): standing with the pelvis
    ``distance`` m in front of the seated pelvis and ``lateral`` m to its side (+x), facing
    ``turn`` radians from the seat's front (0: its back to the seat, as a rollout's approach
    pose stands; pi: facing the seat). The body steps back and turns to its seated feet, then
    sits down."""

    distance: float
    lateral: float
    turn: float

    @classmethod
    def sample(cls, rng: np.random.Generator) -> "SitApproach":
        """Half the sits start with the back to the seat (a rollout's approach pose, 0.75-1.05
        m in front: the official 0.8-1.0 and a margin), three in ten side on (60-110 degrees
        turned), one in five facing it (150-180); up to 0.2 m to either side."""
        kind = rng.choice(3, p=(0.5, 0.3, 0.2))
        sign = 1.0 if rng.random() < 0.5 else -1.0
        turn = (_u(rng, -25.0, 25.0), sign * _u(rng, 60.0, 110.0), sign * _u(rng, 150.0, 180.0))[kind] * DEG
        return cls(distance=_u(rng, 0.75, 1.05), lateral=_u(rng, -0.2, 0.2), turn=turn)


#: Share of the corpus' sits (and stand-ups) that first step to the seat from a
#: :class:`SitApproach`; the rest start standing on their seated feet.
APPROACH_SHARE = 0.75
#: Most a stepping turn turns the body per step, radians.
STEP_TURN = 40.0 * DEG
#: Longest body travel per step when stepping back to a seat, metres.
STEP_BACK = 0.28


def approach_steps(rng: np.random.Generator, style: Style, approach: SitApproach,
                   feet: dict[str, tuple[np.ndarray, float]]) -> tuple[list[Plant], float, Gait]:  # fmt: skip
    """Footsteps from the ``approach`` stance to the seated ``feet[side] = (xy, yaw)``:
    short, slow steps (0.5-0.65 s, low heel and toe roll), turning at most
    :data:`STEP_TURN` and travelling at most :data:`STEP_BACK` per step, the foot on the
    side of the turn (or of the travel) first; the last two steps put each foot on its
    seated spot. Returns the plants, the end time (s) and the gait."""
    gait = replace(Gait.sample(rng, speed=0.5), step_time=_u(rng, 0.5, 0.65), clearance=_u(rng, 0.025, 0.045),
                   heel_roll=_u(rng, 3.0, 8.0) * DEG, toe_roll=_u(rng, 8.0, 14.0) * DEG,
                   hold=(_u(rng, 0.15, 0.5), _u(rng, 0.05, 0.15)))  # fmt: skip
    c0 = np.array([approach.lateral, approach.distance])
    c1 = 0.5 * (feet["left"][0] + feet["right"][0])
    y0 = float(approach.turn)
    dy = float(np.angle(np.exp(-1j * y0)))  # the short way round to facing the front (yaw 0)
    n = max(2, int(np.ceil(abs(dy) / STEP_TURN)) + 1, int(np.ceil(np.linalg.norm(c1 - c0) / STEP_BACK)) + 1)
    if abs(dy) > 10 * DEG:
        first = "left" if dy > 0 else "right"  # a left (counter-clockwise) turn opens with the left foot
    else:
        first = "right" if float(np.dot(c1 - c0, right_xy(y0))) > 0 else "left"
    sides = [first if k % 2 == 0 else _other(first) for k in range(n)]
    steps = []
    for k, side in enumerate(sides, start=1):
        if k >= n - 1:
            steps.append((side, *feet[side]))
            continue
        f = k / (n - 1)
        steps.append((side, *_placed(style, side, c0 + f * (c1 - c0), y0 + f * dy)))
    start = {s: _placed(style, s, c0, y0) for s in SIDES}
    plants, end = _schedule(start, steps, gait)
    return plants, end, gait


#: Joints whose rotations blend from the steps' last frame into the sit over its first
#: frames (the spine, head and arms; the pelvis and legs follow the feet exactly).
_UPPER = [J[n] for n in ("spine1", "spine2", "spine3", "neck", "head", "left_collar", "right_collar", "left_shoulder",
                         "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist")]  # fmt: skip
#: Frames of that blend.
BLEND_FRAMES = 8


def sit_down(rng: np.random.Generator, geom: BodyGeometry, seat_height: float, style: Style | None = None,
             seat_front: float | None = None, speed: float | None = None,
             approach: SitApproach | None = None) -> tuple[Motion, SitInfo]:  # fmt: skip
    """Stand in front of a seat of ``seat_height`` m and sit down (feet planted), hold; label
    ``sit``. ``seat_front``: the seat's front edge (y) in front of the pelvis target, which
    the buttocks must pass above (default :func:`seat_front_for`). ``approach``: start
    there and step back / turn to the seat first (:func:`approach_steps`); default: start
    standing on the seated feet."""
    style = style or Style.sample(rng)
    seat_front = seat_front_for(seat_height) if seat_front is None else seat_front
    fwd, half = _seated_feet(geom, seat_height, rng, style)
    feet = {s: (np.array([(-1.0 if s == "left" else 1.0) * half, fwd]), float((1.0 if s == "left" else -1.0) * style.toe_out * 0.7))
            for s in SIDES}  # fmt: skip
    lead = None
    if approach is not None:
        plants, end, gait = approach_steps(rng, style, approach, feet)
        lead = _stepping(rng, geom, gait, style, plants, end)
    target = np.array([0.0, 0.0, seat_height + geom.sit_offset])
    hold0, hold1 = _u(rng, 0.2, 0.7), _u(rng, 0.4, 1.2)
    duration = np.clip((fwd + target[2]) / (speed if speed else _u(rng, 0.45, 0.6)) * 0.85, 1.2, 2.4)
    t = np.arange(int(np.ceil((hold0 + duration + hold1) * FPS)) + 1) / FPS
    u = (t - hold0) / duration
    ankles = {s: _rocked(geom, feet[s][0], feet[s][1], np.zeros(len(t))) for s in SIDES}
    stand = np.array([0.0, fwd - _u(rng, 0.02, 0.07), geom.pelvis_height - _u(rng, 0.0, 0.015)])
    if lead is not None:
        stand = lead[1][-1]
    lean_max = _u(rng, 28.0, 45.0) * DEG
    lean_sit = _u(rng, -4.0, 8.0) * DEG
    lean = style.lean * 0.5 + (lean_max - style.lean * 0.5) * ramp(u, 0.0, 0.45) - (lean_max - lean_sit) * ramp(u, 0.6, 1.0)
    back = ramp(u, 0.05, 0.85)
    down = ramp(u, 0.18, 1.0)
    pelvis = stand + (target - stand) * np.stack([back, back, down], axis=1)
    g0 = upright(np.zeros(len(t))) @ rot.rot_axis("x", lean)
    floor_z = np.where(pelvis[:, 1] < target[1] + seat_front + BUTTOCK_DEPTH, target[2], -np.inf)
    pelvis = _limit_reach(geom, pelvis, g0, {s: ankles[s][0] for s in SIDES}, floor_z=floor_z)
    fixed = _planted_legs(geom, g0, pelvis, ankles, style)
    settle = ramp(u, 0.55, 1.0)
    reach = ramp(u, 0.0, 0.4) * (1 - settle)
    # hands come to rest on the thighs: upper arms ~20 degrees forward, forearms a little more
    swing = -(0.5 * lean_max * reach + _u(rng, 14.0, 26.0) * DEG * settle)
    elbow = _u(rng, 8.0, 30.0) * DEG * settle
    arms = _arm_locals(style, swing, swing, elbow, elbow)
    breathe = style.breathe * np.sin(2 * np.pi * t / _u(rng, 3.0, 4.5)) * settle
    local = {**_spine_locals(style.lean * 0.3 + 0.25 * (lean - lean_sit) * (1 - settle) + breathe), **arms}
    g = chain_globals(g0, local, fixed)
    g = _finish_head(g, np.zeros(len(t)), style.head_pitch + 0.4 * np.maximum(lean, 0.0))
    if lead is not None:
        g, pelvis = _joined(lead, (g, pelvis))
    motion = motion_from_globals(geom, g, pelvis, "sit", f"{SOURCE}:sit")
    contact = int(np.argmax(np.linalg.norm(pelvis - target, axis=1) < 0.01))
    return motion, SitInfo(target, contact, float(seat_height), np.stack([feet[s][0] for s in SIDES]))


def _joined(first: tuple[np.ndarray, np.ndarray], second: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Two ``(world rotations (T, 22, 3, 3), pelvis (T, 3))`` runs where the second starts
    on the first's last frame, as one run: the second's first frame is dropped and its
    upper body (:data:`_UPPER`) eased from the first's last pose over :data:`BLEND_FRAMES`."""
    (g1, p1), (g2, p2) = first, second
    g2 = g2.copy()
    k = min(BLEND_FRAMES, len(g2) - 1)
    w = smooth_step(np.arange(k + 1) / k)  # (k+1,)
    g2[: k + 1, _UPPER] = rot.slerp(np.broadcast_to(g1[-1, _UPPER], g2[: k + 1, _UPPER].shape), g2[: k + 1, _UPPER],
                                   w[:, None])  # fmt: skip
    return np.concatenate([g1, g2[1:]]), np.concatenate([p1, p2[1:]])


def _planted_legs(geom: BodyGeometry, g0: np.ndarray, pelvis: np.ndarray, ankles: dict, style: Style) -> dict[str, np.ndarray]:
    """Leg world rotations for flat-planted feet ``ankles[side] = (positions, rotations)``."""
    hips = hip_positions(geom, g0, pelvis)
    fixed = {}
    for s in SIDES:
        sgn = 1.0 if s == "left" else -1.0
        a, f = ankles[s]
        knee_dir = np.concatenate([forward_xy(_foot_yaw(f) + sgn * style.knee_out), np.zeros((len(a), 1))], axis=1)
        thigh, shin = leg_ik(geom, s, hips[s], a, knee_dir)
        fixed[f"{s}_hip"], fixed[f"{s}_knee"], fixed[f"{s}_ankle"], fixed[f"{s}_foot"] = thigh, shin, f, f
    return fixed


def stand_up(rng: np.random.Generator, geom: BodyGeometry, seat_height: float, **kwargs) -> tuple[Motion, SitInfo]:
    """A fresh :func:`sit_down` played backwards, labelled ``stand_up`` (the pelvis starts
    on the seat; ``contact`` is the last frame on it)."""
    m, info = sit_down(rng, geom, seat_height, **kwargs)
    rev = m.replace(params=m.params[::-1], actions=("stand_up",) * len(m), source=f"{SOURCE}:stand_up")
    return rev, replace(info, contact=len(m) - 1 - info.contact)


# =========================================================================== lying
@dataclass(frozen=True)
class LieInfo:
    """Where a lie ends (canonical frame): the lying pelvis ``target (3,)``, ``head`` sign
    (+1: head towards +x), the first frame lying (``contact``), the surface height and the
    pelvis point where it sat on the edge."""

    target: np.ndarray
    head: float
    contact: int
    surface_height: float
    sit_point: np.ndarray


def lie_down(rng: np.random.Generator, geom: BodyGeometry, surface_height: float, head: float | None = None,
             depth: float | None = None, style: Style | None = None) -> tuple[Motion, LieInfo]:  # fmt: skip
    """Sit on the edge (y = 0) of a surface of ``surface_height`` m lying at y < 0, lift
    the legs, turn and lie back with the head towards ``head`` (+1: +x, -1: -x) and the
    pelvis ``depth`` m in from the edge; hold; label ``lie``."""
    style = style or Style.sample(rng)
    head = head if head is not None else (1.0 if rng.random() < 0.5 else -1.0)
    depth = depth if depth is not None else _u(rng, 0.3, 0.5)
    edge_in = _u(rng, 0.14, 0.22)
    sit_m, sit_info = sit_down(rng, geom, surface_height, style=style, seat_front=edge_in)
    sit_m = sit_m.transformed(np.eye(3), np.array([0.0, -edge_in, 0.0]))
    sit_m = sit_m.slice(0, sit_info.contact + int(_u(rng, 4, 10)))
    n0 = len(sit_m)
    duration, hold = _u(rng, 1.6, 2.6), _u(rng, 0.5, 1.2)
    t = np.arange(1, int(np.ceil((duration + hold) * FPS)) + 1) / FPS
    u = t / duration
    # the last sitting pose
    last = sit_m.params[-1].astype(np.float64)
    aa = last[:POSE_DIM].reshape(NUM_BODY_JOINTS, 3)
    local0 = rot.from_rotvec(aa)
    start_pelvis = last[TRANSL] + geom.joints[0]
    target = np.array([-head * _u(rng, 0.0, 0.12), -depth, surface_height + geom.lie_offset])
    keys_u = [0.0, 0.3, 0.7, 1.0]
    # backward lean of the trunk, turn, hip and knee flexion at the key times: the thighs rise
    # (lean + hip flexion - 90 degrees > 0) before the legs swing over the surface
    lean_k = np.array([-_forward_lean(local0[0]), 20 * DEG, 65 * DEG, 90 * DEG])
    yaw_k = np.array([0.0, 0.08, 0.85, 1.0]) * head * np.pi / 2
    hip_k = np.array([90.0, _u(rng, 84, 90), _u(rng, 42, 50), _u(rng, 4, 12)]) * DEG
    knee_k = np.array([90.0, _u(rng, 50, 60), _u(rng, 20, 30), _u(rng, 3, 10)]) * DEG
    pos_k = np.array([0.0, 0.08, 0.7, 1.0])
    lean = _pchip(keys_u, lean_k, u)
    yaw = _pchip(keys_u, yaw_k, u)
    hip = _pchip(keys_u, hip_k, u)
    knee = _pchip(keys_u, knee_k, u)
    w = _pchip(keys_u, pos_k, u)
    pelvis = start_pelvis + (target - start_pelvis) * w[:, None]
    pelvis[:, 2] += 0.03 * np.sin(np.pi * np.clip(u, 0, 1))  # lifts slightly while shuffling in
    g0 = upright(yaw) @ rot.rot_axis("x", -lean)
    blend = ramp(u, 0.0, 0.3)
    local = {}
    for s in SIDES:
        sgn = 1.0 if s == "left" else -1.0
        abd = _u(rng, 2, 8) * DEG
        target_hip = rot.rot_axis("x", -hip) @ rot.rot_axis("z", np.full(len(t), sgn * abd))
        local[f"{s}_hip"] = rot.slerp(np.broadcast_to(local0[J[f"{s}_hip"]], target_hip.shape), target_hip, blend)
        local[f"{s}_knee"] = rot.slerp(np.broadcast_to(local0[J[f"{s}_knee"]], target_hip.shape), rot.rot_axis("x", knee), blend)
        local[f"{s}_ankle"] = rot.slerp(np.broadcast_to(local0[J[f"{s}_ankle"]], target_hip.shape),
                                        rot.rot_axis("x", np.full(len(t), _u(rng, 10, 30) * DEG)), blend)  # fmt: skip
    settle = ramp(u, 0.4, 1.0)
    for s in SIDES:
        sgn = 1.0 if s == "left" else -1.0
        # arms along the body, resting on the surface (a little behind the trunk's plane)
        arm_end = rot.rot_axis("x", np.full(len(t), _u(rng, 2, 10) * DEG)) @ rot.rot_axis("z", np.full(len(t), -sgn * _u(rng, 68, 80) * DEG))
        for part, end in ((f"{s}_shoulder", arm_end), (f"{s}_elbow", rot.rot_axis("y", np.full(len(t), -sgn * _u(rng, 0, 12) * DEG)))):
            local[part] = rot.slerp(np.broadcast_to(local0[J[part]], end.shape), end, settle)
    for part in ("spine1", "spine2", "spine3"):
        local[part] = rot.slerp(np.broadcast_to(local0[J[part]], (len(t), 3, 3)), np.broadcast_to(np.eye(3), (len(t), 3, 3)), settle)
    neck_flex = _u(rng, 5, 20) * DEG
    local["neck"] = rot.slerp(np.broadcast_to(local0[J["neck"]], (len(t), 3, 3)), rot.rot_axis("x", np.full(len(t), neck_flex)), settle)
    local["head"] = rot.slerp(np.broadcast_to(local0[J["head"]], (len(t), 3, 3)), np.broadcast_to(np.eye(3), (len(t), 3, 3)), settle)
    g = chain_globals(g0, local, {})
    params = params_from_globals(geom, g, pelvis)
    lie_m = Motion(params, fps=FPS, actions=("lie",) * len(params))
    motion = Motion(np.concatenate([sit_m.params, lie_m.params]), fps=FPS, actions=("lie",) * (n0 + len(params)), source=f"{SOURCE}:lie")
    contact = n0 + int(np.argmax(u >= 1.0))
    return motion, LieInfo(target, float(head), contact, float(surface_height), np.array([0.0, -edge_in]))


def _forward_lean(orient: np.ndarray) -> float:
    """Forward lean (radians) of an upright-facing pelvis rotation ``upright(0) Rx(lean)``."""
    r = upright(0.0).T @ orient
    return float(np.arctan2(r[2, 1], r[1, 1]))


def get_up(rng: np.random.Generator, geom: BodyGeometry, surface_height: float, **kwargs) -> tuple[Motion, LieInfo]:
    """A fresh :func:`lie_down` played backwards, labelled ``stand_up``."""
    m, info = lie_down(rng, geom, surface_height, **kwargs)
    rev = m.replace(params=m.params[::-1], actions=("stand_up",) * len(m), source=f"{SOURCE}:get_up")
    return rev, replace(info, contact=len(m) - 1 - info.contact)


def checked(make, body_model, tries: int = 5):
    """The first of up to ``tries`` draws ``make() -> (motion, info)`` that passes the
    whole-motion clip checks (:func:`ssomotion.data.checks.clip_faults`), as ``(motion,
    info, faults)`` with the faults of the draws before it (one line each); ``(None, None,
    faults)`` when every draw failed."""
    from ssomotion.data.checks import clip_faults

    faults: list[str] = []
    for _ in range(tries):
        motion, info = make()
        found = clip_faults(motion.joints(body_model), motion.vertices(body_model), motion.body_pose, motion.actions, motion.fps)
        if not found:
            return motion, info, faults
        faults.append("; ".join(found))
    return None, None, faults
