"""Synthetic motions: physical sanity (DIMOS contact, floor, seat targets, joint limits),
variation and determinism."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from ssomotion.body.model import default_body_model
from ssomotion.data import checks
from ssomotion.data import synthetic as syn
from ssomotion.data.labels import runs
from ssomotion.data.posing import BodyGeometry
from ssomotion.evaluation import whole_motion as wm

SEEDS = range(6)


@lru_cache(maxsize=1)
def geom():
    return BodyGeometry.of(default_body_model())


@lru_cache(maxsize=None)
def walk(seed: int):
    return syn.walk(np.random.default_rng(seed), geom())


@pytest.mark.parametrize("seed", SEEDS)
def test_walks_are_physical(seed):
    bm = default_body_model()
    m = walk(seed)
    j = m.joints(bm)
    assert m.source.startswith("synthetic") and set(m.actions) == {"walk"}
    assert checks.contact_score(j) >= 0.95
    assert checks.floor_penetration(m.vertices(bm)) <= 0.01
    assert checks.joint_limit_violations(m.body_pose) == {}
    # stance feet do not slide: a foot flat on the floor keeps its toe-base joint in place
    rest = geom().rest_foot_heights()
    low = np.abs(j[:, [7, 8, 10, 11], 2] - rest) < 0.005  # (T, 4) each foot joint at its standing height
    on_floor = low[:, :2] & low[:, 2:]  # (T, 2): ankle and toe base both down: the foot is flat
    assert on_floor.mean() > 0.3
    for side in range(2):  # over every stretch of a flat foot, its toe base stays within 1 cm
        for a, b in runs(tuple("x" if f else "" for f in on_floor[:, side])):
            path = j[a:b, 10 + side, :2]
            assert np.linalg.norm(path - path[0], axis=1).max() < 0.01
    # start and stop standing, cruise at 0.7-1.1 m/s (with a little sway)
    v = np.linalg.norm(np.diff(j[:, 0, :2], axis=0), axis=1) * 30
    assert v[:3].max() < 0.2 and v[-3:].max() < 0.2
    assert 0.55 < np.percentile(v, 75) < 1.25


def test_walk_turns_follow_a_given_path():
    bm = default_body_model()
    theta = np.linspace(0, np.pi / 2, 80)
    path = np.stack([2.0 * (1 - np.cos(theta)), 2.0 * np.sin(theta)], axis=1)  # quarter circle, radius 2 m
    m = syn.walk(np.random.default_rng(3), geom(), path=path)
    j = m.joints(bm)
    d = np.linalg.norm(j[:, 0, :2][:, None] - path[None], axis=-1).min(axis=1)
    assert d.max() < 0.12
    x = j[-1, 2] - j[-1, 1]
    heading = np.degrees(np.arctan2(x[1], x[0]))
    assert abs(heading - (-90)) < 20  # ends facing +x
    assert checks.contact_score(j) >= 0.95


def test_walks_vary_and_repeat_with_their_seed():
    a, b = walk(0), walk(1)
    np.testing.assert_array_equal(walk(0).params, syn.walk(np.random.default_rng(0), geom()).params)
    assert len(a) != len(b) or not np.allclose(a.params, b.params)


@pytest.mark.parametrize("seed, height", [(0, 0.36), (1, 0.45), (2, 0.55), (3, 0.64)])
def test_sitting_down_ends_on_the_seat(seed, height):
    bm = default_body_model()
    m, info = syn.sit_down(np.random.default_rng(seed), geom(), height)
    j = m.joints(bm)
    v = m.vertices(bm)
    assert set(m.actions) == {"sit"}
    assert np.linalg.norm(j[-1, 0] - info.target) < 0.05
    assert info.target[2] == pytest.approx(height + geom().sit_offset)
    assert np.linalg.norm(j[info.contact, 0] - info.target) < 0.01
    # the feet stay planted while sitting down
    assert np.abs(j[:, [7, 8, 10, 11]] - j[:1, [7, 8, 10, 11]]).max() < 0.005
    assert checks.floor_penetration(v) <= 0.01
    assert checks.joint_limit_violations(m.body_pose) == {}
    # nothing sinks into the seat (front edge at seat_front_for), allowing a soft cushion
    front = syn.seat_front_for(height)
    over = (v[..., 1] < front - 0.03) & (np.abs(v[..., 0]) < 0.2) & (v[..., 2] > 0.1)
    assert (np.maximum(height - v[..., 2], 0) * over).max() < 0.07


def test_standing_up_is_a_sit_played_backwards():
    bm = default_body_model()
    m, info = syn.stand_up(np.random.default_rng(5), geom(), 0.47)
    j = m.joints(bm)
    assert set(m.actions) == {"stand_up"}
    assert np.linalg.norm(j[0, 0] - info.target) < 0.01 and j[-1, 0, 2] > 0.85
    assert np.linalg.norm(j[info.contact, 0] - info.target) < 0.01


@pytest.mark.parametrize("seed", range(3))
def test_lying_down_onto_a_bed(seed):
    bm = default_body_model()
    rng = np.random.default_rng(seed)
    h = float(rng.uniform(0.4, 0.6))
    m, info = syn.lie_down(rng, geom(), h)
    j = m.joints(bm)
    v = m.vertices(bm)
    assert set(m.actions) == {"lie"}
    assert np.linalg.norm(j[-1, 0] - info.target) < 0.05
    # lying on the back along x, head towards info.head
    assert abs(j[-1, 15, 2] - j[-1, 0, 2]) < 0.15 and np.sign(j[-1, 15, 0] - j[-1, 0, 0]) == info.head
    assert checks.floor_penetration(v) <= 0.01
    assert checks.joint_limit_violations(m.body_pose) == {}
    over = (v[..., 1] < -0.06) & (v[..., 2] > 0.1)  # inside the surface's edge (y = 0)
    assert (np.maximum(h - v[..., 2], 0) * over).max() < 0.07
    up, _ = syn.get_up(np.random.default_rng(seed), geom(), h)
    assert set(up.actions) == {"stand_up"}


@pytest.mark.parametrize("seed, turn_deg, lateral", [(0, 0.0, 0.1), (1, 90.0, -0.15), (2, -100.0, 0.0), (3, 175.0, 0.05)])
def test_a_sit_steps_back_and_turns_to_the_seat(seed, turn_deg, lateral):
    """From a rollout's approach pose (0.9 m in front, back to the seat), side on, or facing
    the seat: the body starts there, steps and turns onto its seated feet, sits on the
    target facing the front, and the whole clip passes the clip checks."""
    bm = default_body_model()
    approach = syn.SitApproach(distance=0.9, lateral=lateral, turn=np.radians(turn_deg))
    m, info = syn.sit_down(np.random.default_rng(seed), geom(), 0.45, approach=approach)
    j = m.joints(bm)
    assert set(m.actions) == {"sit"}
    assert np.linalg.norm(j[0, 0, :2] - [lateral, 0.9]) < 0.03  # starts standing at the approach
    assert wm.angle_between(wm.facing(j[0]), [-np.sin(approach.turn), np.cos(approach.turn)]) < 12
    assert j[0, 0, 2] > 0.85
    assert np.linalg.norm(j[-1, 0] - info.target) < 0.05 and np.linalg.norm(j[info.contact, 0] - info.target) < 0.01
    assert wm.angle_between(wm.facing(j[-1]), [0.0, 1.0]) < 5  # seated facing the seat's front (+y)
    # it stepped: each foot ends on its seated spot, having left its start
    start_feet, end_feet = j[0, [7, 8], :2], j[-1, [7, 8], :2]
    np.testing.assert_allclose(end_feet, info.feet, atol=0.01)
    assert np.linalg.norm(end_feet - start_feet, axis=1).min() > 0.1
    assert checks.clip_faults(j, m.vertices(bm), m.body_pose, m.actions) == []
    # stance feet do not slide (toe base within 1 cm over every flat stretch)
    rest = geom().rest_foot_heights()
    low = np.abs(j[:, [7, 8, 10, 11], 2] - rest) < 0.005
    on_floor = low[:, :2] & low[:, 2:]
    for side in range(2):
        for a, b in runs(tuple("x" if f else "" for f in on_floor[:, side])):
            assert np.linalg.norm(j[a:b, 10 + side, :2] - j[a, 10 + side, :2], axis=1).max() < 0.01


def test_approach_draws_cover_every_side():
    rng = np.random.default_rng(0)
    turns = np.degrees([syn.SitApproach.sample(rng).turn for _ in range(300)])
    assert (np.abs(turns) < 30).mean() > 0.35 and (np.abs(np.abs(turns) - 85) < 30).mean() > 0.2
    assert (np.abs(turns) > 145).mean() > 0.1 and (turns > 0).mean() > 0.3 and (turns < 0).mean() > 0.3


def test_sits_without_an_approach_keep_their_draws():
    """The approach is optional: without it the sit is the same function of its seed."""
    a, _ = syn.sit_down(np.random.default_rng(7), geom(), 0.5)
    b, _ = syn.sit_down(np.random.default_rng(7), geom(), 0.5, approach=None)
    np.testing.assert_array_equal(a.params, b.params)


def test_clip_checks_name_what_a_person_would_see():
    bm = default_body_model()
    m, _ = syn.sit_down(np.random.default_rng(1), geom(), 0.45, approach=syn.SitApproach(0.9, 0.0, 0.0))
    j, v = m.joints(bm), m.vertices(bm)
    assert checks.clip_faults(j, v, m.body_pose, m.actions) == []
    jump = j.copy()
    jump[40:41] += [0.0, 0.0, -0.5]  # one frame half a metre down
    faults = checks.clip_faults(jump, v, m.body_pose, m.actions)
    assert [f.split(" ")[1] for f in faults] == ["speed", "acceleration", "foot"] and faults[0].endswith("m/s > 3")
    kick = j.copy()
    kick[40, 10] += [0.3, 0.0, 0.0]  # one toe 0.3 m out for a frame: the pelvis does not see it
    (fault,) = checks.clip_faults(kick, v, m.body_pose, m.actions)
    assert fault.startswith("a foot joint moves") and fault.endswith("m/s > 7")
    assert float(fault.split()[4]) > 8.0  # 0.3 m in a frame at 30 fps, give or take the toe's own step
    sunk = v.copy()
    sunk[60, :, 2] -= 0.05 + v[60, :, 2].min()  # the lowest vertex of one frame 5 cm under
    assert checks.clip_faults(j, sunk, m.body_pose, m.actions) == ["a vertex 0.050 m under the floor > 0.01"]
    back = j.copy()
    back[:, 12, 1] -= 0.4  # neck far behind the pelvis (the body faces +y): leaning back
    assert any(f.startswith("trunk leans back") for f in checks.clip_faults(back, v, m.body_pose, m.actions))
    # lying frames lean back by nature: not counted
    assert checks.clip_faults(back, v, m.body_pose, ("lie",) * len(m)) == []
    bent = m.body_pose.copy()
    bent[50, 9:12] = [0.0, 0.0, 2.5]  # a knee (joint 4) twisted 143 degrees sideways
    assert any(f.startswith("beyond joint limits: left_knee") for f in checks.clip_faults(j, v, bent, m.actions))


def test_checked_draws_again_until_a_clip_passes():
    bm = default_body_model()
    good, _ = syn.sit_down(np.random.default_rng(2), geom(), 0.45)
    bad = good.replace(params=good.params - np.array([0.0] * 66 + [0.0, 0.0, 0.3], np.float32))  # 0.3 m under the floor
    draws = iter([(bad, "first"), (good, "second")])
    m, info, faults = syn.checked(lambda: next(draws), bm)
    assert info == "second" and len(faults) == 1 and "under the floor" in faults[0]
    m, info, faults = syn.checked(lambda: (bad, None), bm, tries=3)
    assert m is None and len(faults) == 3


def test_corpus_clips_pass_the_clip_checks_and_some_sits_step_to_the_seat():
    """``synthetic_clips``: every clip passes :func:`checks.clip_faults`; sits and stand-ups
    carry their approach (when they have one) in the clip's meta."""
    from ssomotion.data.clips import Issues
    from ssomotion.data.corpus import synthetic_clips

    bm = default_body_model()
    issues = Issues()
    clips = synthetic_clips(16, 3, bm, issues=issues)
    assert len(clips) == 16 and list(issues) == []
    seated = [c for c in clips if c.meta["kind"] in ("sit", "stand_up")]
    assert len(seated) == 4 and any("approach" in c.meta for c in seated)
    for c in clips:
        m = c.motion
        assert checks.clip_faults(m.joints(bm), m.vertices(bm), m.body_pose, m.actions) == [], c.id
    stepped = next(c for c in seated if "approach" in c.meta)
    assert set(stepped.meta["approach"]) == {"distance", "lateral", "turn_deg"}
