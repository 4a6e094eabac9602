"""Foot-lock clean-up of a synthesised motion (*ours*; not in the paper or its code).

A diffusion model trained as briefly as the shipped one slides its stance foot over the
floor. This pass plants it, the way animation pipelines clean up foot skate, without
touching the path:

1. **Stance.** Per frame the stance foot is the lower foot (SMPL-X foot joint 10 left,
   11 right) while it is within ``height`` of the floor; the other foot takes over only when
   it is ``switch`` lower (hysteresis), and runs shorter than ``min_frames`` join the run
   before them. Above ``height`` (a foot on a bed, a jump) no foot stands.
2. **Targets.** Each stance run locks its foot's ankle and foot joints at their mean
   position over the run, held ``overlap`` frames into its neighbours (double support, so
   one foot stands still while the stance passes to the other); a run through frames that
   must not move (a rollout's start pose) is locked where the foot stands in them. No target
   is farther than ``reach`` from the pelvis in the plane. Between a foot's runs its
   correction (lock - synthesised position) is interpolated linearly, so the foot leaves
   its lock smoothly during the swing.
3. **Fit.** The leg rotations (hips, knees, ankles: joints 1, 2, 4, 5, 7, 8) are fitted by
   Adam through forward kinematics to put the foot joints on their targets, close to the
   synthesised angles and smooth over time, with the toes and heels kept above the floor
   (``floor_weight``) and, given the furniture's SDF, the legs out of the furniture
   (``furniture_weight``). Where the trunk leans back more than ``max_lean_deg`` (the
   model's first steps from a standing start leaned back up to 27 degrees in a gate room),
   the spine rotations (joints 3, 6, 9) are fitted too, against a hinge on that lean
   (``lean_weight``); elsewhere they get no pull and stay as they are. The root, arms and
   translation are left as they are, so the pelvis path -- the goal distance, the time,
   the floor-plan penetration of the trunk -- stays as synthesised. Frames outside ``active`` (in a
   rollout: those of actions other than ``FootLockConfig.actions``, i.e. not walks) come
   back unchanged.
4. **Turns in place.** A walk that ends on an approach pose turns the whole body to the
   approach heading over its last frames (:func:`~ssomotion.synthesis.offsets.turn_to`),
   feet and all. Locked as stance, the feet stayed where they stood while the body turned
   over them, up to 90 degrees off the body, and a gate sit then swivelled a foot on its
   heel as the body sat down, the toe sweeping 0.17 m over the floor. Given the turn's
   frames (:func:`lock_feet_all`'s ``turns``), the feet step instead (:func:`turn_steps`):
   one foot at a time, the one on the side the body turns to first, each lifted
   ``step_lift`` and set down in a standing stance under the turning pelvis (where the
   model's turned feet were, a foot could be in the seat behind: the leg fit then traded
   0.27 m of foot for leg depth), one step per foot for every ``step_deg`` of the turn.
   Those frames are fitted ``step_iterations`` more (a flat foot is slow to rise). On the
   two gate sits whose feet glided 0.17 and 0.19 m (cluttered_80011 from the front,
   cluttered_80007 from behind) the feet start the sit 3-4 degrees off the body's facing
   (44-108 before) and glide 0.02-0.03 m.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import torch

from ssomotion.body.posture import facing, lean_back
from ssomotion.body.skeleton import PELVIS, joint_index
from ssomotion.conventions import FPS
from ssomotion.data.checks import FOOT_SIDES
from ssomotion.errors import ValueRangeError

#: Leg joints whose rotations the fit changes (SMPL-X hips, knees, ankles).
LEG_JOINTS: tuple[int, ...] = tuple(joint_index(f"{side}_{j}") for j in ("hip", "knee", "ankle") for side in ("left", "right"))
#: Spine joints the fit may rotate to take out a backward lean (``FootLockConfig.lean_weight``).
SPINE_JOINTS: tuple[int, ...] = tuple(joint_index(j) for j in ("spine1", "spine2", "spine3"))
#: Adam's eps for the spine rotations (rad): a gradient well under it moves them little.
SPINE_ADAM_EPS = 1e-3
#: Per side (left, right): the (ankle, foot) joints that are locked (the feet the gates read).
FOOT_PAIRS: tuple[tuple[int, int], ...] = FOOT_SIDES
ANKLES: tuple[int, ...] = tuple(ankle for ankle, _ in FOOT_PAIRS)


@dataclass(frozen=True)
class FootLockConfig:
    """Foot-lock settings (ours).

    Attributes:
        height: m; a foot joint this close to the floor can be the stance foot.
        switch: m; the other foot must be this much lower to become the stance foot.
        min_frames: shorter stance runs join the run before them.
        overlap: frames a lock is held before and after its run (double support, so one foot
            stands still while the stance passes from one foot to the other).
        iterations, lr: Adam iterations and learning rate (rad) of the leg fit.
        pose_weight: weight of the squared change of the leg angles (per rad^2) against the
            squared foot-joint error (per m^2).
        ankle_weight: the same for the ankles on top of ``pose_weight`` (> 0: the hips and
            knees carry more of the fit and the foot keeps more of its angle to the shin; 1
            cost 0.025 of gate foot contact on our check, so the default is 0).
        smooth_weight: weight of the squared second difference of that change over frames.
        floor_weight: weight of the squared depth under the floor of the toe and heel points
            (per m^2, summed over the six; *ours*: locking the ankle and foot joints at
            their run means pitched a turning foot 9 cm into the floor). 0: off.
        actions: the rollout locks the frames of these actions only. Ours: walks -- locked
            sits pressed the legs into the seat's front (gate sit penetration mean 2.21 with
            the sit frames locked).
        max_offset: m; no foot joint's target is farther than this from where the model put
            it (None, the default: no bound). Bounds of 0.1 and 0.2 m left the feet sliding
            (gate foot contact of the walk frames 0.77 and 0.82 against 0.91 unbounded, 5
            gate rooms) and did not keep the legs out of the furniture.
        reach: m; no foot joint's target is farther than this from the pelvis in the plane
            (None: no bound). A walking foot lands about a half stride (0.4 m) from under
            the pelvis; locks at a run's mean put feet up to 0.85 m out where the model
            shuffles (feet sliding with the pelvis); 0.5 m left at most 0.57 at the same
            contact (0.909 against 0.912).
        furniture_weight, furniture_tol, leg_points: with a furniture SDF
            (:func:`lock_feet_all`'s ``sdf``), ``furniture_weight * ReLU(depth -
            furniture_tol)^2`` per m^2, summed over the toes, heels and the leg points among
            ``leg_points`` farthest-point samples of the body (:func:`leg_point_ids`): the
            fit keeps the legs out of low furniture beside the path (ours; the model's own
            walks put a foot 10-17 cm into a stool or a box beside the start in some gate
            rooms). 0: off.
        max_lean_deg, lean_weight: the trunk (pelvis -> neck,
            :func:`~ssomotion.body.posture.lean_back`) may lean back this far from the
            vertical before the hinge ``lean_weight * ReLU(lean - max_lean)^2`` (per rad^2)
            acts on the spine rotations (ours: training walks lean back at most 1.5 degrees,
            the gates allow 20). 0: the spine is not fitted.
        max_foot_speed: m/s; a lock target moves at most this fast (synthetic walks swing
            their feet at up to 5.4 m/s): where one foot's two locks meet with no swing
            frames between them (the model's stance passed to the other foot for 4 frames,
            the overlaps took them), the target jumped 0.98 m in one frame, and the flagship
            walk's foot with it (26.6 m/s; the gates allow 7).
        step_lift, step_deg, min_turn_deg: turns in place (module docstring, item 4): a
            stepping foot rises this high (m) mid-step; each foot steps once per
            ``step_deg`` degrees of the turn (rounded up); turns under ``min_turn_deg`` are
            locked as stance (the feet barely move). With ``step_deg`` 90, the gate rooms'
            145-degree turns took 4 steps of 5 frames and a foot swung at 6.7 m/s; 180
            (one step per foot, 10 frames each): at most 4.5.
        step_iterations, step_lr: after the fit, the frames of each turn (and
            ``CROP_MARGIN`` each side) are fitted this many iterations more at this learning
            rate: a foot standing flat took more than the fit's 80 to rise (a standing body
            turning 120 degrees: 1.7 cm of the 5 cm lift; with 100 more at 0.02, 6 cm, at
            0.4 s of the flagship's 4.6 s rollout; with 40 at 0.05, 5.1 cm).
    """

    height: float = 0.08
    switch: float = 0.01
    min_frames: int = 4
    overlap: int = 2
    iterations: int = 80
    lr: float = 0.02
    pose_weight: float = 1e-3
    ankle_weight: float = 0.0
    smooth_weight: float = 0.01
    floor_weight: float = 10.0
    actions: tuple[str, ...] = ("walk",)
    max_offset: float | None = None
    reach: float | None = 0.5
    furniture_weight: float = 10.0
    furniture_tol: float = 0.01
    leg_points: int = 192
    max_lean_deg: float = 10.0
    lean_weight: float = 100.0
    max_foot_speed: float = 5.0
    step_lift: float = 0.05
    step_iterations: int = 40
    step_lr: float = 0.05
    step_deg: float = 180.0
    min_turn_deg: float = 15.0

    def __post_init__(self) -> None:
        if (self.max_offset is not None and self.max_offset <= 0) or (self.reach is not None and self.reach <= 0):
            raise ValueRangeError(f"foot lock max_offset and reach must be > 0 (or None), got {self.max_offset}, {self.reach}")
        if self.height <= 0 or self.switch < 0 or self.min_frames < 1 or self.iterations < 0 or self.lr <= 0:
            raise ValueRangeError(f"foot lock needs height > 0, switch >= 0, min_frames >= 1, iterations >= 0 and "
                                  f"lr > 0, got {self.height}, {self.switch}, {self.min_frames}, {self.iterations}, {self.lr}")


def runs(labels: np.ndarray) -> list[tuple[int, int, int]]:
    """``[(start, end, value)]``: the maximal runs of equal values of ``labels (T,)``."""
    labels = np.asarray(labels)
    if labels.size == 0:
        return []
    cut = np.flatnonzero(np.diff(labels)) + 1
    starts = np.concatenate([[0], cut])
    ends = np.concatenate([cut, [labels.size]])
    return [(int(s), int(e), int(labels[s])) for s, e in zip(starts, ends)]


def stance_feet(foot_z: np.ndarray, floor_z: float = 0.0, config: FootLockConfig = FootLockConfig()) -> np.ndarray:
    """``(T,) int``: the stance foot per frame (0 left, 1 right, -1 none).

    foot_z: ``(T, 2)`` height of the left / right foot joint, metres.
    """
    h = np.asarray(foot_z, np.float64) - floor_z
    if h.ndim != 2 or h.shape[1] != 2:
        raise ValueRangeError(f"foot heights must be (T, 2), got {h.shape}")
    out = np.full(len(h), -1, np.int64)
    cur = -1
    for t, (hl, hr) in enumerate(h):
        low = 0 if hl <= hr else 1
        if h[t, low] > config.height:
            cur = -1
        elif cur == -1 or h[t, cur] > config.height or h[t, low] < h[t, cur] - config.switch:
            cur = low
        out[t] = cur
    merged = out.copy()
    prev = None
    for s, e, v in runs(out):
        if v != -1 and e - s < config.min_frames and prev is not None:
            merged[s:e] = prev
        else:
            prev = v
    return merged


def foot_targets(feet: np.ndarray, stance: np.ndarray, overlap: int = 0, free: np.ndarray | None = None,
                 max_offset: float | None = None, pelvis: np.ndarray | None = None, reach: float | None = None,
                 max_step: float | None = None) -> np.ndarray:
    """``(T, 2, 2, 3)`` targets of the (ankle, foot) joints of both sides.

    feet: ``(T, 2, 2, 3)`` their synthesised positions (side, joint); stance: ``(T,)`` from
    :func:`stance_feet`. A stance run holds its side at the run's mean position (from
    ``overlap`` frames before the run to ``overlap`` frames after it), or, when ``free (T,)
    bool`` is False in some of the run's frames, where the foot stands in those (a foot
    standing at a kept start stays where it stands); between a side's runs its offset from
    the synthesised position is interpolated linearly (held before the first and after the
    last run; zero for a side that never stands). Frames where ``free`` is False keep their
    positions (offset zero), and the offsets next to them are interpolated towards zero.
    Offsets longer than ``max_offset`` (m, per joint) are shortened to it; then, with
    ``pelvis (T, 3)`` and ``reach`` (m), a free frame's target farther than ``reach`` from
    the pelvis in the plane is drawn in to that distance. Last, with ``max_step`` (m per
    frame), where a side's target would move farther than that between two frames (two
    locks of one foot with no swing frames between them: the stance passed to the other
    foot for fewer frames than the overlaps take), its offset is interpolated over enough
    free frames round the jump for the move to take at most ``max_step`` a frame.
    """
    feet = np.asarray(feet, np.float64)
    frames = len(feet)
    offsets = np.zeros_like(feet)
    fixed = np.zeros(frames, bool) if free is None else ~np.asarray(free, bool)
    for side in (0, 1):
        known = np.zeros(frames, bool)
        off = np.zeros((frames, 2, 3))
        for s, e, v in runs(stance):
            if v == side:
                a, b = max(s - overlap, 0), min(e + overlap, frames)
                kept = np.flatnonzero(fixed[a:b]) + a
                anchor = feet[kept, side].mean(0) if len(kept) else feet[s:e, side].mean(0)
                off[a:b] = anchor - feet[a:b, side]
                known[a:b] = True
        off[fixed], known[fixed] = 0.0, True
        if not known.any():
            continue
        idx = np.flatnonzero(known)
        t = np.arange(frames)
        flat = off.reshape(frames, -1)
        offsets[:, side] = np.stack([np.interp(t, idx, flat[idx, k]) for k in range(flat.shape[1])], -1).reshape(frames, 2, 3)
        offsets[known, side] = off[known]
    if max_offset is not None:
        length = np.linalg.norm(offsets, axis=-1, keepdims=True)
        offsets *= np.minimum(1.0, max_offset / np.maximum(length, 1e-12))
    target = feet + offsets
    if reach is not None and pelvis is not None:
        rel = target[..., :2] - np.asarray(pelvis, np.float64)[:, None, None, :2]  # (T, 2, 2, 2)
        far = np.linalg.norm(rel, axis=-1, keepdims=True)
        pull = np.where(fixed[:, None, None, None], 1.0, np.minimum(1.0, reach / np.maximum(far, 1e-12)))
        target[..., :2] -= rel * (1.0 - pull)
    if max_step is not None:
        for side in (0, 1):
            target[:, side] = feet[:, side] + _spread_jumps(feet[:, side], target[:, side] - feet[:, side], fixed, max_step)
    return target


def _spread_jumps(feet: np.ndarray, offset: np.ndarray, fixed: np.ndarray, max_step: float) -> np.ndarray:
    """``offset (T, 2, 3)`` of one foot's joints ``feet (T, 2, 3)``, interpolated linearly
    over a window round each frame where the target ``feet + offset`` moves farther than
    ``max_step`` (the window grows until the move fits, fixed frames excepted)."""
    out = offset.copy()
    frames = len(out)
    for _ in range(8):
        pos = feet + out
        step = np.linalg.norm(np.diff(pos, axis=0), axis=-1).max(-1)  # (T-1,)
        jumps = np.flatnonzero(step > max_step * (1 + 1e-6))
        if not len(jumps):
            break
        for t in jumps:
            half = int(math.ceil(step[t] / max_step / 2.0))
            a, b = max(int(t) - half, 0), min(int(t) + 1 + half, frames - 1)
            if b <= a + 1:
                continue
            w = np.linspace(0.0, 1.0, b - a + 1)[:, None, None]
            inner = ~fixed[a:b + 1]
            out[a:b + 1][inner] = ((1 - w) * out[a] + w * out[b])[inner]
    return out


@functools.lru_cache(maxsize=8)
def _standing_joints(body) -> np.ndarray:
    """``(22, 3)`` joints of ``body`` standing on the floor z = 0 (the named pose "stand")."""
    from ssomotion.body.poses import named_pose, place_on_floor

    with torch.no_grad():
        params = place_on_floor(body, named_pose("stand"))[None]
        return body.joints(torch.as_tensor(params, dtype=torch.float32))[0].numpy().astype(np.float64)


def standing_feet(body) -> np.ndarray:
    """``(2,)`` heights above the floor of the ankle and toe-base joints of ``body``
    standing on it (m; the mannequin: 0.085, 0.026)."""
    return _standing_joints(body)[list(FOOT_SIDES[0]), 2].copy()


def standing_stance(body) -> np.ndarray:
    """``(2, 2, 3)`` the (ankle, toe-base) joints of both feet (left, right) of ``body``
    standing, in its own floor frame: x ahead, y to its left (from the pelvis), z above
    the floor; metres."""
    j = _standing_joints(body)
    ahead = facing(torch.as_tensor(j)).numpy()
    left = np.array([-ahead[1], ahead[0]])
    rel = j[list(FOOT_SIDES)] - j[PELVIS]
    return np.stack([rel[..., :2] @ ahead, rel[..., :2] @ left, j[list(FOOT_SIDES), 2]], axis=-1)


def stance_at(joints: np.ndarray, stance: np.ndarray, floor_z: float) -> np.ndarray:
    """``(2, 2, 3)`` world positions of the feet of a body standing with the pelvis and
    facing of ``joints (22, 3)`` in the ``stance`` of :func:`standing_stance`."""
    ahead = facing(torch.as_tensor(np.asarray(joints, np.float64))).numpy()
    left = np.array([-ahead[1], ahead[0]])
    out = np.empty((2, 2, 3))
    out[..., :2] = joints[PELVIS, :2] + stance[..., :1] * ahead + stance[..., 1:2] * left
    out[..., 2] = floor_z + stance[..., 2]
    return out


#: ``(start, end, degrees)``: a turn in place over frames ``[start, end)`` of a motion, the
#: body turning by ``degrees`` (counter-clockwise seen from above: positive).
Turn = tuple[int, int, float]


def turn_steps(target: np.ndarray, joints: np.ndarray, turn: Turn, stance: np.ndarray, floor_z: float,
               config: FootLockConfig = FootLockConfig()) -> np.ndarray:
    """``target (T, 2, 2, 3)`` (the (ankle, foot) joint targets of both sides, as from
    :func:`foot_targets`) with the frames of ``turn`` replaced by steps (module docstring,
    item 4). ``joints (T, 22, 3)``: the synthesised motion, whose turning pelvis says where
    each step lands: in the body's ``stance`` (:func:`standing_stance`) under the pelvis
    and facing of the frame it lands at, on the floor ``floor_z``. The frames are split
    into ``2 k`` equal swings (``k`` steps per foot, ``ceil(|degrees| / step_deg)``), the two
    feet alternating, the one on the turn's side first; a foot lands at the end of its
    pair of swings, the last time on the turn's last frame. A swing goes from where its
    foot stands (the target at the turn's first frame, then its previous step),
    horizontally by a smoothstep, lifted ``step_lift * sin(pi s)``. Returns a new array."""
    start, end, degrees = turn
    out = np.array(target, np.float64)
    n = end - start
    if abs(degrees) < config.min_turn_deg or n < 4 or start < 0 or end > len(out):
        return out
    k = max(1, math.ceil(abs(degrees) / config.step_deg))
    order = (0, 1) if degrees > 0 else (1, 0)  # turning left (counter-clockwise): the left foot opens first
    edges = np.linspace(start, end, 2 * k + 1).round().astype(int)
    stand = {side: out[start, side].copy() for side in (0, 1)}
    for j in range(k):
        feet = stance_at(joints[edges[2 * j + 2] - 1], stance, floor_z)  # where this pair of steps lands
        for m, side in enumerate(order):
            a, b = edges[2 * j + m], edges[2 * j + m + 1]
            s = (np.arange(a, b) - a + 1) / max(b - a, 1)  # (0, 1]: down on the last frame of the swing
            w = s * s * (3 - 2 * s)
            path = (1 - w)[:, None, None] * stand[side] + w[:, None, None] * feet[side]
            path[..., 2] += config.step_lift * np.sin(np.pi * s)[:, None]
            out[a:b, side] = path
            out[a:b, 1 - side] = stand[1 - side]
            stand[side] = feet[side]
            out[b:end, side] = feet[side]
    return out


@functools.lru_cache(maxsize=8)
def leg_point_ids(body, surface: int) -> torch.Tensor:
    """``(K,)`` mesh vertices on the legs among the ``surface`` farthest-point samples of
    the guidance (:func:`~ssomotion.model.guidance.body_points`): those skinned mostly
    (weight > 0.5) to the hips, knees, ankles and feet."""
    from ssomotion.model.guidance import body_points

    ids = body_points(body, surface).surface_ids
    legs = list(LEG_JOINTS) + [foot for _, foot in FOOT_PAIRS]
    weight = body.smplx.lbs_weights[ids][:, legs].sum(-1)
    return ids[weight.cpu() > 0.5]


@functools.lru_cache(maxsize=8)
def _foot_skinner(body, legs: int):
    """Joints, the six toe / heel points (first) and, with ``legs`` > 0, the leg points of
    :func:`leg_point_ids` in one FK pass (:class:`~ssomotion.body.model.PointSkinner`), or
    None for a body without skinning."""
    from ssomotion.model.guidance import body_points, point_skinner

    ids = body_points(body).foot_ids
    if legs > 0 and hasattr(body, "smplx"):
        ids = torch.cat([ids, leg_point_ids(body, legs)])
    return point_skinner(body, ids)


def lock_feet(body, params: np.ndarray, floor_z: float = 0.0, config: FootLockConfig = FootLockConfig(),
              active: np.ndarray | None = None, sdf=None) -> np.ndarray:
    """``(T, 69)`` ``params`` with planted stance feet (see the module docstring).

    body: a body model with a differentiable ``joints(params (N, 69)) -> (N, 22, 3)``;
    params: ``(T, 69)`` world motion; floor_z: floor height, metres; active: ``(T,) bool``
    the frames that may change (default: all); the others come back exactly as given;
    sdf: the furniture, for the legs' furniture term (see :func:`lock_feet_all`).
    """
    return lock_feet_all(body, [params], floor_z, config, [active], sdf)[0]


#: Frames fitted each side of a motion's active frames (their second differences reach
#: into the frames next to them); the frames further out cannot move and are left out.
CROP_MARGIN = 2


def lock_feet_all(body, motions: Sequence[np.ndarray], floor_z: float = 0.0, config: FootLockConfig = FootLockConfig(),
                  active: Sequence[np.ndarray | None] | None = None, sdf=None,
                  turns: Sequence[Sequence[Turn]] | None = None) -> list[np.ndarray]:
    """:func:`lock_feet` of several motions ``(T_i, 69)`` on one floor (``active[i]`` the
    frames of motion i that may change), fitted in one batch: the motions are stacked along
    the frame axis through one forward-kinematics pass per iteration, and every term is a
    per-motion mean, so each motion's gradient -- and with Adam's per-number steps, its
    result -- is the one it gets alone. Only a motion's active frames (and
    :data:`CROP_MARGIN` each side) are fitted: the others cannot move, and left out they no
    longer cost a forward-kinematics pass. ``sdf``: the furniture's signed distance
    (``query(points (..., 3)) -> (...)`` metres, differentiable; e.g.
    :func:`~ssomotion.synthesis.solid.furniture_sdf`) for the leg points' furniture term
    (None: no such term). ``turns[i]``: motion i's turns in place (:data:`Turn`), whose
    feet step (:func:`turn_steps`) instead of standing (default: none)."""
    out, todo = [], []  # todo: (motion, crop start, crop end, free, targets, turns stepped)
    pairs = torch.tensor(FOOT_PAIRS)  # (2, 2)
    for i, params in enumerate(motions):
        p = np.asarray(params, np.float32)
        if p.ndim != 2 or p.shape[1] != 69:
            raise ValueRangeError(f"foot lock needs a (T, 69) motion, got {p.shape}")
        out.append(p.copy())
        if len(p) < 3 or config.iterations == 0:
            continue
        free = np.ones(len(p), bool) if active is None or active[i] is None else np.asarray(active[i], bool).reshape(-1)
        if free.shape != (len(p),):
            raise ValueRangeError(f"foot lock: active must have one flag per frame ({len(p)}), got {free.shape}")
        with torch.no_grad():
            joints = body.joints(torch.as_tensor(p))
        feet = joints[:, pairs]  # (T, 2, 2, 3)
        stance = np.where(free, stance_feet(feet[:, :, 1, 2].numpy(), floor_z, config), -1)
        stepped = [t for t in (turns[i] if turns is not None else ()) if abs(t[2]) >= config.min_turn_deg]
        for start, end, _ in stepped:
            stance[start:end] = -1  # its feet step: no stance run's mean takes in the turning frames
        if (stance >= 0).any() or stepped:
            on = np.flatnonzero(free)  # fit the active frames and CROP_MARGIN each side (the rest cannot move)
            a, b = max(int(on[0]) - CROP_MARGIN, 0), min(int(on[-1]) + 1 + CROP_MARGIN, len(p))
            target = foot_targets(feet.numpy(), stance, config.overlap, free, config.max_offset,
                                  joints[:, PELVIS].numpy(), config.reach, config.max_foot_speed / FPS)
            for turn in stepped:
                target = turn_steps(target, joints.numpy(), turn, standing_stance(body), floor_z, config)
            todo.append((i, a, b, free[a:b], target[a:b], stepped))
    if not todo:
        return out
    fitted = _fit_legs(body, [_Chunk(out[i][a:b], t, f, len(out[i])) for i, a, b, f, t, _ in todo], floor_z, config,
                       sdf, config.iterations)
    for (i, a, b, *_), q in zip(todo, fitted):
        out[i][a:b] = q
    steps = [(i, a, max(s - CROP_MARGIN, 0), min(e + CROP_MARGIN, len(out[i])), f, t)
             for i, a, _, f, t, turns_ in todo for s, e, _ in turns_]  # (motion, crop start, window, free, targets)
    if steps and config.step_iterations > 0:  # the steps' frames fitted further: lifting a flat foot takes longer
        fitted = _fit_legs(body, [_Chunk(out[i][s:e], t[s - a:e - a], f[s - a:e - a], len(out[i]))
                                  for i, a, s, e, f, t in steps], floor_z, config, sdf, config.step_iterations, config.step_lr)
        for (i, _, s, e, *_), q in zip(steps, fitted):
            out[i][s:e] = q
    return out


@dataclass(frozen=True)
class _Chunk:
    """Frames of one motion in a leg fit: ``params (N, 69)``, the foot joint ``target (N, 2,
    2, 3)``, ``free (N,) bool`` (the frames whose angles may change) and ``frames``, the
    whole motion's length (the fit's terms are means over it)."""

    params: np.ndarray
    target: np.ndarray
    free: np.ndarray
    frames: int


def _fit_legs(body, chunks: Sequence[_Chunk], floor_z: float, config: FootLockConfig, sdf, iterations: int,
              lr: float | None = None) -> list[np.ndarray]:
    """The leg (and spine) rotations of the ``chunks`` fitted together by Adam (module
    docstring, item 3); their ``(N_i, 69)`` params."""
    pairs = torch.tensor(FOOT_PAIRS)  # (2, 2)
    sizes = [len(c.params) for c in chunks]
    full = np.array([c.frames for c in chunks], float)  # the means are over the whole motion's frames
    x = torch.as_tensor(np.concatenate([c.params for c in chunks]).astype(np.float32))
    target = torch.as_tensor(np.concatenate([c.target for c in chunks]), dtype=x.dtype)
    gate = torch.as_tensor(np.concatenate([c.free for c in chunks]), dtype=x.dtype)[:, None]  # inactive frames keep their angles
    motion = np.repeat(np.arange(len(chunks)), sizes)
    per_frame = torch.tensor(1.0 / full[motion], dtype=x.dtype)
    same = motion[2:] == motion[:-2]  # second differences inside one motion
    per_triple = torch.tensor(np.where(same, 1.0 / (full[motion[:-2]] - 2), 0.0), dtype=x.dtype)
    fitted = LEG_JOINTS + (SPINE_JOINTS if config.lean_weight > 0 else ())
    dims = torch.tensor([3 * j + k for j in fitted for k in range(3)])  # joint j's axis-angle: params[3j : 3j + 3]
    legs = torch.zeros(len(x), 3 * len(LEG_JOINTS), requires_grad=True)
    spine = torch.zeros(len(x), len(dims) - legs.shape[1], requires_grad=True)
    weight = torch.full((len(dims),), config.pose_weight)
    weight[[i for i, d in enumerate(dims.tolist()) if d // 3 in ANKLES]] += config.ankle_weight
    from ssomotion.model.guidance import FOOT_KEYPOINTS  # the skinner's first points: toes and heels

    furniture = sdf is not None and config.furniture_weight > 0
    feet_points = _foot_skinner(body, config.leg_points if furniture else 0) \
        if config.floor_weight > 0 or furniture else None
    max_lean = math.radians(config.max_lean_deg)
    # Adam takes a full step even for a gradient near 0; the spine's large eps keeps the
    # specks it gets away from the lean hinge (the thighs' skinning, a hinge just at its
    # threshold) from turning it, so a motion comes out the same in a batch as alone
    opt = torch.optim.Adam([{"params": [legs]}, {"params": [spine], "eps": SPINE_ADAM_EPS}], lr=config.lr if lr is None else lr)
    for _ in range(iterations):
        with torch.enable_grad():
            delta = torch.cat([legs, spine], dim=1)
            q = x.index_add(1, dims, delta * gate)
            if feet_points is None:
                joints = body.joints(q)
                err = (joints[:, pairs] - target).pow(2).sum((1, 2, 3))
            else:
                joints, pts = feet_points(q)
                err = (joints[:, pairs] - target).pow(2).sum((1, 2, 3))
                err = err + config.floor_weight * torch.relu(floor_z - pts[:, :len(FOOT_KEYPOINTS), 2]).pow(2).sum(-1)
                if furniture:
                    depth = torch.relu(-sdf.query(pts) - config.furniture_tol)
                    err = err + config.furniture_weight * depth.pow(2).sum(-1)
            if config.lean_weight > 0:
                err = err + config.lean_weight * torch.relu(lean_back(joints) - max_lean).pow(2)
            loss = ((err + (weight * delta.pow(2)).sum(1)) * per_frame).sum()
            bend = (delta[2:] - 2 * delta[1:-1] + delta[:-2]).pow(2).sum(1)
            loss = loss + config.smooth_weight * (bend * per_triple).sum()
            opt.zero_grad(set_to_none=True)
            loss.backward()
        opt.step()
    with torch.no_grad():
        q = x.index_add(1, dims, torch.cat([legs, spine], dim=1) * gate).numpy()
    ends = np.cumsum(sizes)
    return [q[e - n:e] for n, e in zip(sizes, ends)]
