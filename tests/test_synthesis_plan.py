"""plan_tasks: sub-tasks -> walks, target poses and inserted transitions."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from ssomotion.body import default_body_model
from ssomotion.errors import SSOMotionError
from ssomotion.model.sdf import SceneSDF
from ssomotion.occupancy import BodyFrame, voxelize
from ssomotion.scene.rooms import DEMO_STAND_POSE, demo_room
from ssomotion.synthesis import Planner, Task, parse_instructions, plan_instructions, plan_tasks
from ssomotion.synthesis.instructions import ObjectRef
from ssomotion.synthesis.navigation import Navigator

SOFA, ARMCHAIR, BED = 1, 4, 6



@lru_cache(maxsize=1)
def demo():
    scene = demo_room()
    occ = voxelize(scene)
    return scene, occ, Navigator(occ), SceneSDF.from_occupancy(occ).query, default_body_model()


@lru_cache(maxsize=1)
def planner() -> Planner:
    scene, occ, nav, sdf, body = demo()
    return Planner(scene, occ, body, sdf=sdf, navigator=nav)


def plan(text: str, start=DEMO_STAND_POSE):
    p = planner()
    return p.plan(parse_instructions(text, p.catalog, origin_xy=start[:2]), start)


def summary(steps):
    return [(s.action, s.object_instance, s.inserted) for s in steps]


def assert_path_ok(step):
    nav = planner().navigator
    walk = nav.map(step.path.radius)
    for a, b in zip(step.path.waypoints[:-1], step.path.waypoints[1:]):
        assert walk.segment_walkable(a, b)
    np.testing.assert_allclose(step.path.waypoints[0], step.start_xy)
    np.testing.assert_allclose(step.path.goal, step.goal_xy)
    assert step.duration == pytest.approx(step.path.duration) and step.duration > 0


@pytest.mark.slow
def test_walk_to_the_sofa_then_sit_on_it():
    steps = plan("walk to the sofa, then sit on it")
    assert summary(steps) == [("walk", SOFA, False), ("sit", SOFA, False)]
    walk, sit = steps
    assert_path_ok(walk)
    target = sit.target
    assert walk.target is target and sit.goal_params is target.params
    np.testing.assert_allclose(walk.goal_xy, target.approach_xy)
    assert walk.goal_heading_deg == pytest.approx(target.approach_heading_deg)
    assert walk.goal_params is not None and walk.goal_params.shape == (69,)
    np.testing.assert_allclose(sit.start_xy, walk.goal_xy)
    np.testing.assert_allclose(sit.goal_xy, target.pelvis[:2])
    np.testing.assert_allclose(sit.goal_pelvis, target.pelvis)
    np.testing.assert_allclose(walk.goal_pelvis[:2], walk.goal_xy, atol=1e-5)
    assert 5 <= sit.hold_frames <= 10 and sit.duration > 0 and sit.frames > sit.hold_frames
    assert sit.task.text == "sit on it" and walk.task.text == "walk to the sofa"


def test_a_far_sit_gets_a_walk_to_its_approach_first():
    steps = plan("sit on the armchair")
    assert summary(steps) == [("walk", ARMCHAIR, True), ("sit", ARMCHAIR, False)]
    assert_path_ok(steps[0])
    np.testing.assert_allclose(steps[0].goal_xy, steps[1].target.approach_xy)
    assert steps[0].task is steps[1].task


def test_walking_away_from_a_seat_stands_up_first():
    steps = plan("sit on the armchair, then walk to the bed and lie down")
    assert summary(steps) == [("walk", ARMCHAIR, True), ("sit", ARMCHAIR, False), ("stand_up", ARMCHAIR, True),
                              ("walk", BED, False), ("lie", BED, False)]
    sit, stand, walk = steps[1:4]
    np.testing.assert_allclose(stand.goal_xy, sit.target.leave_xy)
    np.testing.assert_allclose(walk.start_xy, stand.goal_xy)
    assert stand.goal_params.shape == (69,) and stand.duration > 0
    assert_path_ok(walk)


@pytest.mark.slow
def test_sit_and_lie_on_the_same_object_need_no_standing_up():
    assert summary(plan("walk to the sofa and lie on it, then sit on it")) == [
        ("walk", SOFA, False), ("lie", SOFA, False), ("sit", SOFA, False)]


def test_sitting_elsewhere_stands_up_and_walks():
    steps = plan("sit on the armchair, then sit on the chair near the dining table")
    chair = steps[-1].object_instance
    assert chair in (9, 10, 11, 12)
    assert summary(steps) == [("walk", ARMCHAIR, True), ("sit", ARMCHAIR, False), ("stand_up", ARMCHAIR, True),
                              ("walk", chair, True), ("sit", chair, False)]
    assert_path_ok(steps[3])


def test_explicit_stand_up_and_standing_already():
    assert summary(plan("stand up and walk to 0 1")) == [("walk", None, False)]
    steps = plan("sit on the armchair, stand up")
    assert summary(steps)[-1] == ("stand_up", ARMCHAIR, False)


def test_walk_to_an_object_ends_next_to_it():
    scene = demo()[0]
    (walk,) = plan("walk to the bed")
    bed = scene.object(BED).bbox
    gap = np.hypot(*np.maximum(0, np.maximum(bed[0, :2] - walk.goal_xy, walk.goal_xy - bed[1, :2])))
    assert 0.15 <= gap <= 0.35  # the loose agent radius from the bed, a cell or so
    assert_path_ok(walk)
    assert walk.goal_params is None and walk.target is None


def test_walk_to_a_point_and_start_frames():
    (walk,) = plan("walk to 0.3 1.8")
    np.testing.assert_allclose(walk.goal_xy, (0.3, 1.8))
    frame = BodyFrame.from_heading_deg((-0.3, -0.25, 0.93), 0.0)
    (again,) = plan_tasks(*demo()[:2], [Task("walk", (0.3, 1.8), "walk")], frame, demo()[4],
                          sdf=demo()[3], navigator=demo()[2])
    np.testing.assert_allclose(again.path.waypoints, walk.path.waypoints)


def test_plan_instructions_and_errors():
    scene, occ, nav, sdf, body = demo()
    steps = plan_instructions("go to the bed and lie down", scene, occ, DEMO_STAND_POSE, body, sdf=sdf, navigator=nav)
    assert summary(steps) == [("walk", BED, False), ("lie", BED, False)]
    with pytest.raises(SSOMotionError, match="start must be"):
        planner().plan([Task("walk", (0.0, 0.0), "walk")], (1.0, 2.0))
    with pytest.raises(SSOMotionError, match="unreachable"):
        planner().plan([Task("walk", (40.0, 0.0), "walk")], DEMO_STAND_POSE)
    with pytest.raises(SSOMotionError, match="no object #77"):
        planner().plan([Task("sit", ObjectRef(77, "chair"), "sit")], DEMO_STAND_POSE)


def test_plans_are_deterministic():
    a = plan("walk to the sofa, then sit on it")
    b = Planner(*demo()[:2], demo()[4], sdf=demo()[3], navigator=demo()[2]).plan(
        parse_instructions("walk to the sofa, then sit on it", planner().catalog, origin_xy=DEMO_STAND_POSE[:2]), DEMO_STAND_POSE)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.goal_xy, y.goal_xy)
        if x.goal_params is not None:
            np.testing.assert_array_equal(x.goal_params, y.goal_params)
