"""The foot-lock clean-up: stance detection, lock targets, and the leg fit on the real body."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ssomotion.body.model import BodyModel
from ssomotion.body.poses import named_pose
from ssomotion.data.checks import foot_twist
from ssomotion.errors import ValueRangeError
from ssomotion.evaluation.metrics import contact_score
from ssomotion.synthesis.api import Synthesizer
from ssomotion.synthesis.footlock import (
    FOOT_PAIRS, LEG_JOINTS, SPINE_JOINTS, FootLockConfig, foot_targets, lock_feet, lock_feet_all, runs, stance_feet,
)
from ssomotion.synthesis.rollout import RolloutConfig


@pytest.fixture(scope="module")
def body():
    return BodyModel(None)


def test_runs():
    assert runs(np.array([1, 1, -1, 0, 0, 0])) == [(0, 2, 1), (2, 3, -1), (3, 6, 0)]
    assert runs(np.array([], int)) == []


def test_stance_is_the_lower_foot_with_hysteresis_and_no_stance_in_the_air():
    cfg = FootLockConfig(height=0.06, switch=0.01, min_frames=1)
    z = np.array([[0.02, 0.05],   # left lower -> left
                  [0.03, 0.025],  # right lower, but by less than the switch -> still left
                  [0.05, 0.02],   # right lower by 0.03 -> right
                  [0.09, 0.08],   # both above the height -> none
                  [0.02, 0.10]])  # left
    np.testing.assert_array_equal(stance_feet(z, 0.0, cfg), [0, 0, 1, -1, 0])
    # the floor height is subtracted
    np.testing.assert_array_equal(stance_feet(z + 1.0, 1.0, cfg), [0, 0, 1, -1, 0])
    # runs shorter than min_frames join the run before them
    z2 = np.array([[0.02, 0.05]] * 4 + [[0.05, 0.02]] * 2 + [[0.02, 0.05]] * 4)
    assert stance_feet(z2, 0.0, FootLockConfig(min_frames=3)).tolist() == [0] * 10
    assert stance_feet(z2, 0.0, FootLockConfig(min_frames=2)).tolist() == [0] * 4 + [1] * 2 + [0] * 4
    with pytest.raises(ValueRangeError, match=r"\(T, 2\)"):
        stance_feet(np.zeros((4, 3)))
    with pytest.raises(ValueRangeError, match="foot lock needs"):
        FootLockConfig(height=0.0)


def test_targets_hold_each_run_and_interpolate_the_offset_between_runs():
    frames = 12
    feet = np.zeros((frames, 2, 2, 3))
    feet[..., 0] = np.arange(frames)[:, None, None] * 0.1  # every foot joint slides along x
    stance = np.array([0] * 4 + [1] * 4 + [0] * 4)
    tg = foot_targets(feet, stance, overlap=0)
    # left (side 0) stands in frames 0-3 and 8-11: held at the runs' mean x
    np.testing.assert_allclose(tg[:4, 0, :, 0], 0.15)
    np.testing.assert_allclose(tg[8:, 0, :, 0], 0.95)
    # between them its offset goes linearly from the first run's last one (-0.15) to the
    # second run's first one (+0.15)
    off = tg[3:9, 0, 0, 0] - feet[3:9, 0, 0, 0]
    np.testing.assert_allclose(off, np.linspace(-0.15, 0.15, 6), atol=1e-12)
    # right (side 1) stands once: held there, its offset held before and after
    np.testing.assert_allclose(tg[4:8, 1, :, 0], 0.55)
    np.testing.assert_allclose(tg[:4, 1, 0, 0] - feet[:4, 1, 0, 0], 0.15)
    # the overlap extends a lock into its neighbours' frames
    tg2 = foot_targets(feet, stance, overlap=2)
    np.testing.assert_allclose(tg2[2:10, 1, :, 0], 0.55)
    # a side that never stands keeps its positions
    np.testing.assert_array_equal(foot_targets(feet, np.zeros(frames, int))[:, 1], feet[:, 1])


def test_two_locks_of_one_foot_with_no_swing_between_spread_their_jump():
    """The model slides the left foot 0.8 m while it stands, hands the stance to the right
    foot for 4 frames and takes it back: with overlaps of 2 the left's two locks meet and
    its target jumps 0.8 m in one frame (the flagship walk's foot did, at 26.6 m/s). With
    ``max_step`` the jump is spread over enough frames to take at most that a frame."""
    frames = 30
    feet = np.zeros((frames, 2, 2, 3))
    feet[:, 0, :, 1] = np.linspace(0.0, 0.8, frames)[:, None]  # the left foot drifts forward
    stance = np.array([0] * 13 + [1] * 4 + [0] * 13)
    jump = foot_targets(feet, stance, overlap=2)
    step = lambda tg: np.linalg.norm(np.diff(tg[:, 0, 0, :2], axis=0), axis=-1)  # noqa: E731
    assert step(jump).max() > 0.3
    spread = foot_targets(feet, stance, overlap=2, max_step=5.0 / 30)
    assert step(spread).max() <= 5.0 / 30 + 1e-9
    np.testing.assert_allclose(spread[:5, 0], jump[:5, 0])  # the locks away from the jump stay
    np.testing.assert_allclose(spread[-5:, 0], jump[-5:, 0])
    np.testing.assert_array_equal(spread[:, 1], jump[:, 1])  # the right foot's targets as they were


def _gliding_stand(body, speed: float = 0.3, frames: int = 20) -> np.ndarray:
    """A standing pose slid forward at ``speed`` m/s: both feet skate."""
    p = np.repeat(np.asarray(named_pose("stand", body), np.float32)[None], frames, 0)
    p[:, 67] += speed * np.arange(frames) / 30.0
    return p


def test_targets_are_bounded_anchored_at_kept_frames_and_within_reach():
    frames = 20
    feet = np.zeros((frames, 2, 2, 3))
    feet[..., 0] = np.arange(frames)[:, None, None] * 0.03  # both feet slide 0.57 m along x: no step
    stance = np.zeros(frames, int)  # the left foot "stands" the whole time
    free = np.ones(frames, bool)
    free[:3] = False  # a kept start
    # unbounded, a run holding kept frames is locked where the foot stands in them (x = 0.03 on average) ...
    tg = foot_targets(feet, stance, free=free)
    np.testing.assert_allclose(tg[3:, 0, :, 0], 0.03)
    np.testing.assert_array_equal(tg[:3], feet[:3])  # ... and the kept frames are not moved
    # ... so the end of the run is dragged 0.54 m back; bounded, no target is more than 0.1 m off
    bounded = foot_targets(feet, stance, free=free, max_offset=0.1)
    shift = np.linalg.norm(bounded - feet, axis=-1)
    assert shift.max() == pytest.approx(0.1) and shift[-1, 0].min() == pytest.approx(0.1)
    np.testing.assert_array_equal(bounded[:3], feet[:3])
    assert np.abs(np.diff(bounded[:, 0, 0, 0])).max() <= 0.03 + 1e-12  # the targets move on no faster than the foot
    # reach: a foot 0.6 m behind the pelvis is drawn in to 0.45 m (kept frames are not)
    pelvis = np.zeros((frames, 3))
    pelvis[:, 0] = feet[:, 0, 0, 0] + 0.6
    near = foot_targets(feet, np.full(frames, -1), free=free, pelvis=pelvis, reach=0.45)
    gap = np.linalg.norm(near[..., :2] - pelvis[:, None, None, :2], axis=-1)
    np.testing.assert_allclose(gap[3:], 0.45)
    np.testing.assert_array_equal(near[:3], feet[:3])
    with pytest.raises(ValueRangeError, match="max_offset and reach"):
        FootLockConfig(reach=0.0)


def test_lock_plants_a_sliding_foot_and_changes_only_the_legs(body):
    p = _gliding_stand(body)
    j0 = body.joints(torch.as_tensor(p)).numpy()
    q = lock_feet(body, p, float(j0[:, [10, 11], 2].min()) - 0.01)
    j1 = body.joints(torch.as_tensor(q)).numpy()
    before, after = contact_score(j0), contact_score(j1)
    assert before < 0.85 and after > 0.95, (before, after)
    leg = sorted(3 * j + k for j in LEG_JOINTS for k in range(3))
    other = [d for d in range(69) if d not in leg]
    np.testing.assert_array_equal(q[:, other], p[:, other])  # root, spine, arms, translation untouched
    np.testing.assert_allclose(j1[:, 0], j0[:, 0], atol=1e-6)  # so the pelvis path is the same
    # the stance foot stands still: its joints move less than 2 cm over the clip
    side = int(np.argmin(j0[0, [10, 11], 2]))
    assert np.ptp(j1[:, list(FOOT_PAIRS[side])], axis=0).max() < 0.02


def test_lock_leaves_a_motion_without_stance_alone(body):
    p = _gliding_stand(body)
    p[:, 68] += 0.5  # half a metre above the floor: no foot stands
    np.testing.assert_array_equal(lock_feet(body, p, 0.0), p)
    np.testing.assert_array_equal(lock_feet(body, p, 0.0, FootLockConfig(iterations=0)), p)
    with pytest.raises(ValueRangeError, match=r"\(T, 69\)"):
        lock_feet(body, p[:, :60])


@pytest.mark.slow
def test_rollout_locks_feet_at_the_end_unless_switched_off(tiny_ckpt):
    synth = Synthesizer(tiny_ckpt)
    ctx = synth.prepare(None)
    runs_ = {}
    for lock in (False, True):
        # despike off: on the tiny random model it rebuilds whole frames after the lock
        cfg = RolloutConfig(steps=2, extra_rounds=0, guidance=False, seed=3, foot_lock=lock, despike=False)
        ro, _ = synth.rollout(ctx, "walk to 0.5 0.4", (-0.3, -0.25, 0.0), cfg)
        runs_[lock] = ro.run().params[0]
    off, on = runs_[False], runs_[True]
    assert off.shape == on.shape
    leg = sorted(3 * j + k for j in LEG_JOINTS for k in range(3))
    spine = [3 * j + k for j in SPINE_JOINTS for k in range(3)]  # fitted where the trunk leans back
    other = [d for d in range(69) if d not in leg + spine]
    np.testing.assert_allclose(on[:, other], off[:, other], atol=1e-6)  # root, arms, translation
    assert not np.allclose(on[:, leg], off[:, leg])
    h = RolloutConfig().history
    np.testing.assert_array_equal(on[:h], off[:h])  # the start pose's frames stay as given


def test_inactive_frames_come_back_exactly(body):
    p = _gliding_stand(body, frames=24)
    floor = float(body.joints(torch.as_tensor(p))[:, [10, 11], 2].min()) - 0.01
    active = np.arange(24) < 12
    q = lock_feet(body, p, floor, active=active)
    np.testing.assert_array_equal(q[12:], p[12:])  # e.g. the sit after a walk is left as sampled
    assert not np.allclose(q[:12], p[:12])
    assert FootLockConfig().actions == ("walk",)
    with pytest.raises(ValueRangeError, match="one flag per frame"):
        lock_feet(body, p, floor, active=active[:5])


@pytest.mark.slow
def test_the_lock_keeps_toes_and_heels_above_the_floor(body):
    """A stance run whose second half stands 5 cm lower: its lock target (the run's mean)
    is under the floor for the first half's toes; with the floor term the fitted legs keep
    the toes and heels higher than without it."""
    from ssomotion.body.poses import place_on_floor
    from ssomotion.model.guidance import body_points, point_skinner

    stand = place_on_floor(body, named_pose("stand"))
    clip = np.repeat(stand[None], 20, 0)
    clip[10:, 68] -= 0.05
    feet = point_skinner(body, body_points(body).foot_ids)

    def lowest(p):
        with torch.no_grad():
            return feet(torch.as_tensor(p, dtype=torch.float32))[1][..., 2].amin(-1).numpy()

    on = lowest(lock_feet(body, clip, 0.0, FootLockConfig()))
    off = lowest(lock_feet(body, clip, 0.0, FootLockConfig(floor_weight=0.0)))
    assert on[10:].mean() > off[10:].mean() + 0.005


def _box_sdf(lo, hi, voxel: float = 0.02):
    """The SDF of one box ``[lo, hi]`` (metres) on a 2 cm grid around it."""
    from ssomotion.model.sdf import SceneSDF, signed_distance

    origin = np.asarray(lo, float) - 0.3
    shape = np.ceil((np.asarray(hi, float) + 0.3 - origin) / voxel).astype(int)
    centres = origin + voxel * np.stack(np.meshgrid(*[np.arange(n) for n in shape], indexing="ij"), -1)
    solid = np.all((centres >= lo) & (centres <= hi), axis=-1)
    return SceneSDF(signed_distance(solid, voxel), origin, voxel)


def test_the_lock_keeps_the_legs_out_of_furniture_beside_them(body):
    """A low box over the outer side of the left shin of a gliding body (10 cm deep): with the furniture SDF
    the fit turns the leg out of it (without, the leg stays in)."""
    from ssomotion.synthesis.footlock import leg_point_ids
    from ssomotion.model.guidance import posed_vertices

    p = _gliding_stand(body)
    j0 = body.joints(torch.as_tensor(p)).numpy()
    floor = float(j0[:, [10, 11], 2].min()) - 0.01
    ids = leg_point_ids(body, 192)
    assert 20 < len(ids) < 150  # the legs' share of the body's surface samples
    left = float(j0[:, 7, 1].max())  # left ankle: the box's inner face 4 cm inside it, on its outer side
    sdf = _box_sdf((j0[:, 7, 0].min() - 0.3, left - 0.04, floor), (j0[:, 7, 0].max() + 0.3, left + 0.4, floor + 0.35))

    def depth(q):
        pts = posed_vertices(body, torch.as_tensor(q), ids)
        return float(torch.relu(-sdf.query(pts)).max())

    plain, kept = lock_feet(body, p, floor), lock_feet(body, p, floor, sdf=sdf)
    assert depth(p) > 0.03 and depth(plain) > 0.03
    assert depth(kept) < 0.03 and depth(kept) < depth(p) / 3, (depth(p), depth(kept))
    # the stance foot is still planted
    j1 = body.joints(torch.as_tensor(kept)).numpy()
    assert contact_score(j1) > 0.9
    np.testing.assert_allclose(j1[:, 0], j0[:, 0], atol=1e-6)  # the pelvis path is the same


@pytest.mark.slow
def test_motions_locked_together_each_get_their_own_result(body):
    """:func:`lock_feet_all` fits several motions in one batch with the result each gets
    alone (per-motion means, Adam's per-number steps), a motion's inactive frames exactly
    as given, and one without stance untouched."""
    glide = _gliding_stand(body, frames=24)
    fast = _gliding_stand(body, speed=0.6, frames=31)
    high = _gliding_stand(body, frames=12)
    high[:, 68] += 0.5
    floor = float(body.joints(torch.as_tensor(glide))[:, [10, 11], 2].min()) - 0.01
    active = [np.arange(24) >= 6, None, None]
    together = lock_feet_all(body, [glide, fast, high], floor, active=active)
    alone = [lock_feet(body, m, floor, active=a) for m, a in zip([glide, fast, high], active)]
    for t, a in zip(together, alone):
        np.testing.assert_allclose(t, a, atol=1e-5)
    assert not np.allclose(together[1], fast)  # it did lock
    np.testing.assert_array_equal(together[0][:6], glide[:6])
    np.testing.assert_array_equal(together[2], high)


def test_the_lock_straightens_a_trunk_leaning_back(body):
    """A gliding body whose trunk leans back up to 25 degrees over frames 6-13 (the model's
    first steps from a standing start did): the fit turns the spine until no frame leans back
    more than about the hinge's 10 degrees, mostly in the leaning frames (the smoothness term
    spreads a little of it to their neighbours); the feet are still planted and the pelvis
    path is the same."""
    from ssomotion.body.posture import lean_back

    p = _gliding_stand(body)
    bend = np.zeros(len(p))
    bend[6:14] = np.sin(np.linspace(0, np.pi, 10)[1:-1])  # 0 -> 1 -> 0 over frames 6-13

    def lean_deg(q):
        return np.degrees(lean_back(body.joints(torch.as_tensor(q, dtype=torch.float32))).numpy())

    for sign in (1.0, -1.0):  # the spine axis that bends the trunk backward
        q = p.copy()
        for j in SPINE_JOINTS:
            q[:, 3 * j] = p[:, 3 * j] + sign * 0.25 * bend
        if lean_deg(q).max() > 20:
            break
    leaning = q.astype(np.float32)
    assert 20 < lean_deg(leaning).max() < 35, lean_deg(leaning).max()
    j0 = body.joints(torch.as_tensor(leaning)).numpy()
    floor = float(j0[:, [10, 11], 2].min()) - 0.01
    fixed = lock_feet(body, leaning, floor)
    assert lean_deg(fixed).max() < 12.5, lean_deg(fixed).max()  # before: about 27
    spine = [3 * j + k for j in SPINE_JOINTS for k in range(3)]
    moved = np.abs(fixed[:, spine] - leaning[:, spine]).max(1)
    assert moved[6:14].max() > 0.05 and moved[[0, 1, 2, 18, 19]].max() < 0.3 * moved[6:14].max(), moved.round(3)
    j1 = body.joints(torch.as_tensor(fixed)).numpy()
    np.testing.assert_allclose(j1[:, 0], j0[:, 0], atol=1e-6)  # the pelvis path is the same
    assert contact_score(j1) > 0.9
    # switched off, the spine is not fitted
    off = lock_feet(body, leaning, floor, FootLockConfig(lean_weight=0.0))
    np.testing.assert_array_equal(off[:, spine], leaning[:, spine])


def _turning_stand(body, degrees: float, frames: int = 30, turn: int = 20) -> tuple[np.ndarray, np.ndarray, float]:
    """A standing body turning in place by ``degrees`` over its last ``turn`` frames (as a
    walk's end turns to its approach heading), its joints and its floor height."""
    from ssomotion.synthesis.offsets import turn_to

    p = np.repeat(np.asarray(named_pose("stand", body), np.float64)[None], frames, 0)
    p = turn_to(p, degrees, 0.0, turn).astype(np.float32)
    j = body.joints(torch.as_tensor(p)).numpy().astype(np.float64)
    return p, j, float(j[:, [10, 11], 2].min()) - 0.026


def test_turn_steps_lift_one_foot_at_a_time_and_land_in_the_turned_stance(body):
    from ssomotion.synthesis.footlock import stance_at, standing_stance, turn_steps

    _, j, floor = _turning_stand(body, 120.0)
    held = np.repeat(j[:1, list(FOOT_PAIRS)], len(j), 0)  # a lock holding both feet where they stood
    stance = standing_stance(body)
    cfg = FootLockConfig()
    out = turn_steps(held, j, (10, 30, 120.0), stance, floor, cfg)
    np.testing.assert_array_equal(out[:10], held[:10])  # before the turn: as given
    lift = out[..., 0, 2] - (floor + stance[0, 0, 2])  # (T, 2) ankle above its standing height
    cfg1 = FootLockConfig(step_deg=60.0)  # 2 steps per foot (the default 180: 1)
    out2 = turn_steps(held, j, (10, 30, 120.0), stance, floor, cfg1)
    for o, n in ((out, 1), (out2, 2)):
        up = o[..., 0, 2] - (floor + stance[0, 0, 2]) > 0.01  # (T, 2) a foot in the air
        assert not (up[:, 0] & up[:, 1]).any()  # never both at once
        for side in (0, 1):  # n steps per foot
            assert len([s for s, e, v in runs(up[:, side].astype(int)) if v]) == n
    # turning left (counter-clockwise): the left foot steps first, lifted step_lift mid-swing
    first = np.flatnonzero(np.abs(np.diff(out[..., 0, 2], axis=0)).max(-1) > 1e-9)[0] + 1
    assert lift[first, 0] > 0 and lift[first, 1] < 1e-6
    assert lift.max() == pytest.approx(cfg.step_lift, abs=0.01)
    np.testing.assert_allclose(out[-1], stance_at(j[-1], stance, floor), atol=1e-9)  # down in the turned stance
    np.testing.assert_array_equal(turn_steps(held, j, (10, 30, 10.0), stance, floor, cfg), held)  # a small turn: no steps
    right = turn_steps(held, j, (10, 30, -120.0), stance, floor, cfg)  # clockwise: the right foot first
    first = np.flatnonzero(np.abs(np.diff(right[..., 0, 2], axis=0)).max(-1) > 1e-9)[0] + 1
    assert right[first, 1, 0, 2] > right[first, 0, 0, 2]


@pytest.mark.slow
def test_the_lock_steps_through_a_turn_in_place_instead_of_twisting_the_legs(body):
    p, j, floor = _turning_stand(body, 120.0)
    held = lock_feet_all(body, [p], floor)[0]  # stance all through: the feet stay put
    stepped = lock_feet_all(body, [p], floor, turns=[[(10, 30, 120.0)]])[0]
    jh, js = (body.joints(torch.as_tensor(q)).numpy().astype(np.float64) for q in (held, stepped))
    assert foot_twist(jh[-1:]).max() > 60  # the body turned over its planted feet
    assert foot_twist(js[-1:]).max() < 25  # the feet turned with it
    assert (js[10:, [7, 8], 2] - js[:1, [7, 8], 2]).max() > 0.03  # by stepping: a foot was lifted
