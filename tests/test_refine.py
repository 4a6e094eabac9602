"""Issue 14's rollout clean-ups: the smooth temporal basis of the final guidance, the
round / landing offsets and the whole-motion refinement of interaction frames (real body
model, real forward kinematics)."""

from __future__ import annotations

import dataclasses

import math

import numpy as np
import pytest
import torch

from ssomotion.body.model import default_body_model
from ssomotion.body.poses import named_pose, place_on_floor
from ssomotion.model.config import ACTIONS, GuidanceConfig
from ssomotion.model.guidance import BodyPoints, GuidanceTargets, SceneGuidance, temporal_basis
from ssomotion.model.sdf import SceneSDF
from ssomotion.occupancy import BodyFrame, SceneOccupancy
from ssomotion.semantics.vocab import GLOBAL
from ssomotion.synthesis.offsets import inertialise, land, turn_to
from ssomotion.synthesis.refine import InteractionRefiner, RefineConfig, Run, interaction_runs
from ssomotion.synthesis.targets import pose_at

SIT = ACTIONS.index("sit")


@pytest.fixture(scope="module")
def body():
    return default_body_model()


@pytest.fixture(scope="module")
def stand(body) -> np.ndarray:
    """(69,) standing on the floor z = 0 above the origin, facing +y."""
    return place_on_floor(body, named_pose("stand")).astype(np.float64)


def _box_sdf(lo_xyz, hi_xyz) -> SceneSDF:
    lo, n = np.array([-1.2, -1.2, -0.2]), 60
    solid = np.zeros((n, n, n), bool)
    a = np.round((np.array(lo_xyz) - lo) / 0.04).astype(int)
    b = np.round((np.array(hi_xyz) - lo) / 0.04).astype(int)
    solid[a[0]:b[0], a[1]:b[1], a[2]:b[2]] = True
    idx = np.argwhere(solid)
    occ = SceneOccupancy.from_voxels(idx, np.full((len(idx), 3), 90), np.full(len(idx), GLOBAL.id_of("table")), 0.04, lo,
                                     np.array([n] * 3))
    return SceneSDF.from_occupancy(occ)


def _joints(body, p: np.ndarray) -> np.ndarray:
    with torch.no_grad():
        return body.joints(torch.as_tensor(np.asarray(p, np.float32))).numpy()


def _lowest(body, p: np.ndarray) -> np.ndarray:
    with torch.no_grad():
        return body(torch.as_tensor(np.asarray(p, np.float32))).vertices[..., 2].amin(-1).numpy()


# --------------------------------------------------------------------------- basis
def test_temporal_basis_is_orthonormal_zero_on_fixed_frames_and_spreads_a_push():
    q = temporal_basis(40, 5, 6.0, dtype=torch.float64, free_to=34)
    torch.testing.assert_close(q.T @ q, torch.eye(q.shape[1], dtype=torch.float64), atol=1e-9, rtol=0)
    assert q[:5].abs().max() < 1e-12 and q[34:].abs().max() < 1e-12
    push = torch.zeros(40, dtype=torch.float64)
    push[20] = 1.0
    smooth = q @ (q.T @ push)
    assert 0.05 < smooth[20] < 0.5  # a single-frame push is spread ...
    assert smooth[18] > 0.5 * smooth[20] and smooth[22] > 0.5 * smooth[20]  # ... over its neighbours
    assert temporal_basis(30, 30).shape == (30, 0)


def test_final_guidance_cannot_drag_a_single_frame(body, stand):
    """One frame of a standing clip stands in a box; the final refinement pushes it out by
    moving its neighbours with it: the frame-to-frame change of the displacement stays a
    fraction of the displacement (the per-frame steps moved that frame alone)."""
    clip = np.repeat(stand[None], 30, 0)
    clip[15, 66] += 0.6  # frame 15 stands 0.6 m along x, inside the box
    sdf = _box_sdf([0.45, -0.3, 0.0], [0.85, 0.3, 0.6])
    x = torch.tensor(clip, dtype=torch.float32)[None]
    targets = GuidanceTargets(action=torch.tensor([SIT]), sdf=sdf)
    g = SceneGuidance(GuidanceConfig(), BodyPoints(body), targets)
    out = g.refine(x.clone(), free_from=5, iterations=8)
    d = (out - x)[0, :, 66:].norm(dim=-1)  # translation displacement per frame, m
    assert d[15] > 0.02  # it moved out of the box
    assert d[14] > 0.5 * d[15] and d[16] > 0.5 * d[15]
    assert d[:5].max() < 1e-7  # history untouched
    assert g.losses(out)["penetration"].item() < g.losses(x)["penetration"].item()


# --------------------------------------------------------------------------- offsets
def test_inertialise_starts_at_the_history_and_fades_out(body, stand):
    rng = np.random.default_rng(0)
    new = np.repeat(stand[None], 30, 0) + rng.normal(0, 0.01, (30, 69))
    hist = stand.copy()
    hist[66:] += [0.2, -0.1, 0.0]
    hist[:3] = (torch.tensor(hist[:3]) + torch.tensor([0.0, 0.0, 0.3])).numpy()
    out = inertialise(hist, new, 5, 10)
    np.testing.assert_array_equal(out[:5], new[:5])
    np.testing.assert_array_equal(out[16:], new[16:])
    j_out, j_new, j_hist = _joints(body, out), _joints(body, new), _joints(body, hist[None])[0]
    # the first new frame continues from the history with the round's own step
    np.testing.assert_allclose(j_out[5] - j_hist, j_new[5] - j_new[4], atol=0.01)
    assert np.linalg.norm(np.diff(j_out[5:, 0], axis=0), axis=1).max() < 0.06  # no jump while it fades


def test_land_and_turn_end_exactly_and_leave_the_early_frames(body, stand):
    walk = np.repeat(stand[None], 25, 0)
    walk[:, 67] += np.linspace(0, 0.8, 25)  # walking +y
    target = pose_at(body, "sit", 180.0, (0.0, 1.2, 0.5)).astype(np.float64)
    out = land(walk, target, 20)
    np.testing.assert_allclose(_joints(body, out[-1:]), _joints(body, target[None]), atol=1e-4)
    np.testing.assert_array_equal(out[:4], walk[:4])
    turned = turn_to(walk, 180.0, 0.0, 20)
    j = _joints(body, turned)
    assert abs((BodyFrame.from_joints(j[-1]).heading_deg - 180.0 + 180) % 360 - 180) < 1e-3
    np.testing.assert_allclose(j[:, 0], _joints(body, walk)[:, 0], atol=1e-5)  # turns in place: same pelvis path
    heading = np.array([BodyFrame.from_joints(f).heading_deg for f in j])
    assert np.abs(np.diff(np.unwrap(np.radians(heading)))).max() < math.radians(180 / 20 * 1.6)  # spread, not a snap


# --------------------------------------------------------------------------- refinement
class _Task:
    def __init__(self, action, goal=None, hold=8):
        self.action, self.goal_params, self.hold_frames = action, goal, hold


def _sit_down(body, stand, target, walk_frames=20, sit_frames=40):
    """A walk of ``walk_frames`` then a linear blend from standing to ``target``."""
    walk = np.repeat(stand[None], walk_frames, 0)
    walk[:, 67] += np.linspace(-0.4, 0.0, walk_frames)
    w = np.linspace(0, 1, sit_frames)[:, None]
    sit = (1 - w) * stand[None] + w * target[None]
    params = np.concatenate([walk, sit])
    actions = ["walk"] * walk_frames + ["sit"] * sit_frames
    tasks = [0] * walk_frames + [1] * sit_frames
    return params, actions, tasks


@pytest.mark.slow
def test_refinement_takes_out_a_frame_under_the_floor_and_keeps_the_walk(body, stand):
    target = pose_at(body, "sit", 180.0, (0.0, -0.05, 0.55)).astype(np.float64)
    params, actions, tasks = _sit_down(body, stand, target)
    params[40, 68] -= 0.5  # one sit frame 0.5 m down: under the floor, a 15 m/s jump each way
    params[-8:] = params[-1]
    plan = [_Task("walk"), _Task("sit", target.astype(np.float32))]
    runs = interaction_runs(actions, tasks, plan)
    assert [(r.start, r.end, r.hold) for r in runs] == [(20, 60, 8)]
    out = InteractionRefiner(body, None, 0.0).refine(params, runs)
    np.testing.assert_array_equal(out[:20], params[:20].astype(np.float32))  # walk frames as given
    before, after = _lowest(body, params), _lowest(body, out)
    assert before[40] < -0.3 and after.min() > -0.05
    speed = np.linalg.norm(np.diff(_joints(body, out)[:, 0], axis=0), axis=1) * 30
    assert speed.max() <= 3.0
    assert np.linalg.norm(_joints(body, out[-1:])[0, 0] - _joints(body, target[None])[0, 0]) < 0.05


@pytest.mark.slow
def test_refinement_pulls_the_end_onto_the_target_and_out_of_the_furniture(body, stand):
    """The sit ends 40 degrees and 0.2 m off its target with the legs in a box: the fit
    brings the pelvis onto the target, turns the body most of the way and lowers the depth."""
    target = pose_at(body, "sit", 180.0, (0.0, -0.05, 0.55)).astype(np.float64)
    off = pose_at(body, "sit", 220.0, (0.2, -0.05, 0.55)).astype(np.float64)
    params, actions, tasks = _sit_down(body, stand, off)
    sdf = _box_sdf([0.36, -0.6, 0.0], [0.68, -0.2, 0.45])  # where the turned pose's shins hang, not the target's
    plan = [_Task("walk"), _Task("sit", target.astype(np.float32))]
    refiner = InteractionRefiner(body, sdf, 0.0, RefineConfig(iterations=150))
    out = refiner.refine(params, interaction_runs(actions, tasks, plan))
    j_end, j_goal = _joints(body, out[-1:])[0], _joints(body, target[None])[0]
    assert np.linalg.norm(j_end[0] - j_goal[0]) < 0.06
    heading = BodyFrame.from_joints(j_end).heading_deg
    assert abs((heading - 180.0 + 180) % 360 - 180) < 30.0

    def depth(p):
        with torch.no_grad():
            pts = refiner.skinner(torch.as_tensor(p, dtype=torch.float32))[1]
            return torch.relu(-sdf.query(pts)).amax().item()

    assert depth(params[-1:]) > 0.05 and depth(out[-1:]) < 0.5 * depth(params[-1:])
    assert depth(out[20:]) < depth(params[20:])


@pytest.mark.slow
def test_refinement_keeps_the_trunk_from_falling_back(body, stand):
    """Sit frames whose trunk leans 40 degrees back mid-descent (a body falling onto the
    seat) come out leaning back at most a little past the lean term's threshold."""
    from ssomotion.evaluation.whole_motion import lean_back

    target = pose_at(body, "sit", 180.0, (0.0, -0.05, 0.55)).astype(np.float64)
    params, actions, tasks = _sit_down(body, stand, target)
    tilt = np.zeros(len(params))
    tilt[22:58] = np.radians(40.0) * np.clip(2.0 * np.sin(np.linspace(0, np.pi, 36)), 0.0, 1.0)  # held, not a spike
    spine = 3 * 3  # spine1's axis-angle (joint 3): bend the trunk back about the body's x axis
    params[:, spine] -= tilt
    plan = [_Task("walk"), _Task("sit", target.astype(np.float32))]
    before = lean_back(_joints(body, params))
    cfg = RefineConfig()
    out = InteractionRefiner(body, None, 0.0, cfg).refine(params, interaction_runs(actions, tasks, plan))
    after = lean_back(_joints(body, out))
    assert before.max() > 30.0 and after.max() < cfg.max_lean_deg + 8.0
    off = InteractionRefiner(body, None, 0.0, RefineConfig(w_lean=0.0)).refine(params, interaction_runs(actions, tasks, plan))
    assert lean_back(_joints(body, off)).max() > after.max() + 10.0  # it is the lean term that does it
    # a lie-down lies back: its runs get no lean term
    lie_runs = [dataclasses.replace(r, action="lie") for r in interaction_runs(actions, tasks, plan)]
    lying = InteractionRefiner(body, None, 0.0, cfg).refine(params, lie_runs)
    assert lean_back(_joints(body, lying)).max() > after.max() + 10.0


@pytest.mark.slow
def test_refinement_plants_a_flat_foot_that_glides_while_sitting(body, stand):
    """The whole body slides 0.15 m sideways and back while it stands before sitting down:
    its flat feet glide 0.3 m (the gate's ``foot_slide``). The planted-feet term keeps them
    where they stand (0.01 m left); without it the smoothness terms take out part of the
    hump and leave about five times as much (0.05 m)."""
    from ssomotion.data.checks import foot_slide

    target = pose_at(body, "sit", 0.0, (0.0, -0.3, 0.56)).astype(np.float64)  # seated feet about where it stands
    params, actions, tasks = _sit_down(body, stand, target, sit_frames=50)
    params[20:40] = stand  # stands 20 frames, then sits down over 30
    w = np.linspace(0, 1, 30)[:, None]
    params[40:] = (1 - w) * stand[None] + w * target[None]
    params[20:40, 66] += 0.15 * np.sin(np.linspace(0.0, np.pi, 20))
    plan = [_Task("walk"), _Task("sit", target.astype(np.float32))]
    runs = interaction_runs(actions, tasks, plan)
    before = foot_slide(_joints(body, params)[20:41])  # the standing frames (the blend's feet dip under the floor)
    planted = InteractionRefiner(body, None, 0.0).refine(params, runs)
    loose = InteractionRefiner(body, None, 0.0, RefineConfig(w_plant=0.0)).refine(params, runs)
    after, without = foot_slide(_joints(body, planted)[20:41]), foot_slide(_joints(body, loose)[20:41])
    assert before > 0.25 and after < before / 10 and without > 3 * after, (before, after, without)
    np.testing.assert_array_equal(planted[:20], params[:20].astype(np.float32))  # the walk as given


def test_refinement_turns_the_end_to_the_targets_facing(body, stand):
    """A sit that ends 15 degrees turned from its target at the target's place: the facing
    term turns the hips onto the target's facing (the joint offsets alone move each hip
    about 3 cm for it and leave most of the turn)."""
    from ssomotion.evaluation.whole_motion import angle_between, facing

    target = pose_at(body, "sit", 180.0, (0.0, -0.05, 0.55)).astype(np.float64)
    turned = pose_at(body, "sit", 195.0, (0.0, -0.05, 0.55)).astype(np.float64)
    params, actions, tasks = _sit_down(body, stand, turned)
    plan = [_Task("walk"), _Task("sit", target.astype(np.float32))]
    goal = facing(_joints(body, target[None])[0])

    def error(cfg):
        out = InteractionRefiner(body, None, 0.0, cfg).refine(params, interaction_runs(actions, tasks, plan))
        return angle_between(facing(_joints(body, out[-1:])[0]), goal)

    assert angle_between(facing(_joints(body, params[-1:])[0]), goal) > 14.0
    with_term, without = error(RefineConfig()), error(RefineConfig(w_facing=0.0, w_turn=0.0))
    assert with_term < 4.0 and without > with_term + 4.0, (with_term, without)


def test_refinement_turns_onto_the_seat_the_short_way_at_a_steady_rate(body):
    """A sit (already facing the target's way, 180) whose frames turn 60 degrees the wrong
    way and back (the shipped model turns its sits counter-clockwise whatever the seat): the
    turn term keeps every frame near the steady path (here: no turn at all), and without it
    the body still swings out by most of the 60 degrees."""
    from ssomotion.body.rotations import axis_angle_to_matrix, matrix_to_axis_angle, rotation_about_z
    from ssomotion.evaluation.whole_motion import angle_between, facing

    standing = pose_at(body, "stand", 180.0, (0.0, 0.45, 0.93)).astype(np.float64)
    target = pose_at(body, "sit", 180.0, (0.0, -0.05, 0.55)).astype(np.float64)
    params, actions, tasks = _sit_down(body, standing, target)
    swing = np.radians(60.0) * np.sin(np.linspace(0.0, np.pi, 40))  # out and back over the sit frames
    for k, a in enumerate(swing):  # turn the sit frames about the vertical through the pelvis
        turn = rotation_about_z(float(a), torch.float64)
        params[20 + k, :3] = matrix_to_axis_angle(turn @ axis_angle_to_matrix(torch.as_tensor(params[20 + k, :3]))).numpy()
    plan = [_Task("walk"), _Task("sit", target.astype(np.float32))]
    goal = facing(_joints(body, target[None])[0])

    def worst(cfg):
        out = InteractionRefiner(body, None, 0.0, cfg).refine(params, interaction_runs(actions, tasks, plan))
        return max(angle_between(f, goal) for f in facing(_joints(body, out[20:])))

    before = max(angle_between(f, goal) for f in facing(_joints(body, params[20:])))
    steady, free = worst(RefineConfig()), worst(RefineConfig(w_turn=0.0))
    assert before > 55.0 and steady < 10.0 and free > 30.0, (before, steady, free)


def test_refine_config_checks():
    from ssomotion.errors import ValueRangeError

    with pytest.raises(ValueRangeError, match="refinement"):
        RefineConfig(lr=0)
    assert Run(0, 2, None).hold == 1


def test_final_guidance_only_for_the_refine_actions(body, stand):
    """A mixed batch: the walk row is refined toward its hint, the sit row (not in
    ``refine_actions``) comes back as it went in."""
    x = torch.tensor(np.repeat(stand[None], 30, 0), dtype=torch.float32)[None].repeat(2, 1, 1)
    points = BodyPoints(body)
    joints = points.joints(x.reshape(-1, 69)).reshape(2, 30, 22, 3)
    mask = torch.zeros(2, 30, 22, dtype=torch.bool)
    mask[:, -1, 0] = True
    targets = GuidanceTargets(action=torch.tensor([ACTIONS.index("walk"), SIT]), hint=joints + 0.3, hint_mask=mask)
    g = SceneGuidance(GuidanceConfig(), points, targets, refine_actions=("walk", "stand_up"))
    out = g.refine(x.clone(), free_from=5, iterations=4)
    assert not torch.equal(out[0], x[0]) and torch.equal(out[1], x[1])
    none = SceneGuidance(GuidanceConfig(), points, targets, refine_actions=())
    assert none.refine(x, free_from=5, iterations=4) is x


@pytest.mark.slow
def test_motions_refined_together_each_get_their_own_result(body, stand):
    """:meth:`InteractionRefiner.refine_many` fits the windows of several motions in one
    batch (one forward-kinematics pass per iteration) with the result each gets alone: a
    sit with a frame under the floor, a lie-down (no lean term) and a walk (no run)."""
    target = pose_at(body, "sit", 180.0, (0.0, -0.05, 0.55)).astype(np.float64)
    sit, actions, tasks = _sit_down(body, stand, target)
    sit[40, 68] -= 0.5
    lie = sit.copy()
    lie[:, 67] += 0.3
    walk = sit[:20].copy()
    plan = [_Task("walk"), _Task("sit", target.astype(np.float32))]
    runs_ = interaction_runs(actions, tasks, plan)
    lie_runs = [dataclasses.replace(r, action="lie", goal=None) for r in runs_]
    sdf = _box_sdf([0.36, -0.6, 0.0], [0.68, -0.2, 0.45])
    refiner = InteractionRefiner(body, sdf, 0.0, RefineConfig(iterations=60))
    together = refiner.refine_many([sit, lie, walk], [runs_, lie_runs, []])
    alone = [refiner.refine(m, r) for m, r in [(sit, runs_), (lie, lie_runs), (walk, [])]]
    for t, a in zip(together, alone):
        np.testing.assert_allclose(t, a, atol=1e-4)
    assert _lowest(body, together[0]).min() > -0.1  # the refinement did act
    np.testing.assert_array_equal(together[2], walk.astype(np.float32))
