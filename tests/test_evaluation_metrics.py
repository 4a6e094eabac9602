"""Benchmark metrics on hand-built cases with known answers (synthetic point 'bodies'), plus
one pass through the real body model."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from ssomotion.errors import ValueRangeError
from ssomotion.evaluation.metrics import (
    INTERACTION_SELECTION,
    LOCOMOTION_SELECTION,
    MetricConfig,
    aggregate,
    completion_time,
    contact_score,
    distance_to_polygon,
    goal_distances_xy,
    goal_reach,
    interaction_metrics,
    interaction_penetration,
    locomotion_metrics,
    locomotion_penetration,
    mpjpe,
    mpvpe,
    penetration_per_frame,
    prediction_metrics,
    select_best,
)
from ssomotion.evaluation.object_sdf import ObjectSDF

FPS = 30.0


def still_joints(t: int = 30, foot_z: float = 0.02) -> np.ndarray:
    """(T, 22, 3) a 'body' standing still: joints on a vertical line, feet at ``foot_z``."""
    j = np.zeros((22, 3))
    j[:, 2] = np.linspace(0.0, 1.6, 22)
    j[[7, 8, 10, 11], 2] = foot_z
    j[[7, 10], 0], j[[8, 11], 0] = -0.1, 0.1
    return np.repeat(j[None], t, axis=0)


def sliding(joints: np.ndarray, velocity: tuple[float, float, float], fps: float = FPS) -> np.ndarray:
    """Every joint moves at ``velocity`` (m/s)."""
    t = np.arange(len(joints))[:, None, None] / fps
    return joints + t * np.asarray(velocity)


def half_plane(xy: np.ndarray) -> np.ndarray:
    """Walkable where x < 0."""
    return np.asarray(xy)[:, 0] < 0.0


# --------------------------------------------------------------------------- contact
def test_contact_standing_still_is_one():
    assert contact_score(still_joints()) == pytest.approx(1.0, abs=1e-12)


def test_contact_sliding_at_one_metre_per_second():
    j = sliding(still_joints(), (1.0, 0.0, 0.0))
    assert contact_score(j, FPS) == pytest.approx(math.exp(-(1.0 - 0.075)), rel=1e-9)


def test_contact_speed_is_the_central_difference_of_the_slowest_foot_joint():
    j = still_joints()
    j[:, [7, 10]] = sliding(j[:, [7, 10]], (0.5, 0, 0))  # left foot slides at 0.5 m/s
    j[:, [8, 11]] = sliding(j[:, [8, 11]], (0, 2.0, 0))  # right foot at 2 m/s
    assert contact_score(j) == pytest.approx(math.exp(-(0.5 - 0.075)), rel=1e-9)
    # central differences: a jump on one frame counts in the two frames around it only
    k = still_joints(5)
    k[2:, [7, 8, 10, 11], 0] += 0.03  # all feet jump 3 cm between frames 1 and 2
    v = 0.03 * FPS / 2
    expected = (2 * math.exp(-(v - 0.075)) + 1.0) / 3  # frames 1, 2 moved, frame 3 still
    assert contact_score(k) == pytest.approx(expected, rel=1e-9)


def test_contact_height_uses_the_lowest_foot_joint_and_the_floor():
    j = still_joints(foot_z=0.15)
    assert contact_score(j) == pytest.approx(math.exp(-(0.15 - 0.05)), rel=1e-9)
    below = still_joints(foot_z=-0.10)  # |z| counts: a foot 10 cm under the floor is penalised
    assert contact_score(below) == pytest.approx(math.exp(-(0.10 - 0.05)), rel=1e-9)
    raised = still_joints(foot_z=0.52)  # standing on a 0.5 m platform
    assert contact_score(raised, floor=0.5) == pytest.approx(1.0)
    both = sliding(still_joints(foot_z=0.25), (0.0, 1.0, 0.0))
    assert contact_score(both) == pytest.approx(math.exp(-(1 - 0.075)) * math.exp(-(0.25 - 0.05)), rel=1e-9)


def test_contact_needs_three_frames_and_foot_joints():
    with pytest.raises(ValueRangeError):
        contact_score(still_joints(2))
    with pytest.raises(ValueRangeError):
        contact_score(np.zeros((10, 8, 3)))


# --------------------------------------------------------------------------- goal distance
def test_goal_reach_min_last_and_success():
    t = 31
    j = still_joints(t)
    j = sliding(j, (1.0, 0.0, 0.0))  # walks 1 m along +x in 1 s
    goal = (1.5, 0.0)
    d = goal_distances_xy(j, goal)
    # the joint nearest the goal is the right foot / ankle column at x = +0.1 from the pelvis line
    assert d[0] == pytest.approx(1.4) and d[-1] == pytest.approx(0.4)
    r = goal_reach(j, goal)
    assert r == pytest.approx({"min_dist": 0.4, "last_dist": 0.4, "success": 0.0})
    back = np.concatenate([j, j[::-1]])  # goes there and comes back
    r = goal_reach(back, (1.15, 0.3, 9.0))  # z of the goal is ignored
    assert r["min_dist"] == pytest.approx(math.hypot(0.05, 0.3)) and r["success"] == 0.0
    assert goal_reach(back, (1.15, 0.1))["success"] == 1.0
    assert r["last_dist"] == pytest.approx(math.hypot(1.05, 0.3))


# --------------------------------------------------------------------------- locomotion penetration
def test_locomotion_penetration_fractions():
    rng = np.random.default_rng(0)
    t, v = 10, 40
    verts = np.column_stack([-rng.uniform(0.1, 1.0, t * v), rng.uniform(-1, 1, t * v), rng.uniform(0, 1.7, t * v)]).reshape(t, v, 3)
    verts[:4, :10, 0] *= -1  # frames 0-3: a quarter of the vertices over the obstacle (x > 0)
    out = locomotion_penetration(verts, half_plane, joints=still_joints(t) - [0.5, 0, 0])
    assert out["pene"] == pytest.approx((4 * 0.75 + 6 * 1.0) / 10)
    assert out["pene_all"] == pytest.approx(0.6)
    assert out["pene_foot"] == 1.0


def test_locomotion_penetration_accepts_an_object_with_is_walkable():
    class Map:
        def is_walkable(self, xy):
            return half_plane(xy)

    verts = np.zeros((3, 5, 3)) - [1.0, 0.0, 0.0]
    assert locomotion_penetration(verts, Map())["pene"] == 1.0
    with pytest.raises(ValueRangeError):
        locomotion_penetration(verts, lambda xy: np.ones(3, bool))  # wrong length back


def test_completion_time():
    assert completion_time(108) == pytest.approx(3.6)
    assert completion_time(80, fps=40) == pytest.approx(2.0)
    with pytest.raises(ValueRangeError):
        completion_time(-1)


def test_locomotion_metrics_bundle():
    j = sliding(still_joints(61) - [1.5, 0, 0], (1.0, 0, 0))  # pelvis from x=-1.5 to 0.5
    verts = j[:, :, :] + [0.0, 0.05, 0.0]
    m = locomotion_metrics(j, verts, goal=(0.4, 0.0), is_walkable=lambda xy: xy[:, 0] < 100)
    assert set(m) == {"min_dist", "last_dist", "success", "contact", "pene", "pene_all", "pene_foot", "time", "num_frames"}
    assert m["success"] == 1.0 and m["pene"] == 1.0 and m["time"] == pytest.approx(61 / 30)
    assert m["contact"] == pytest.approx(math.exp(-(1 - 0.075)))


# --------------------------------------------------------------------------- interaction penetration
def box_sdf() -> ObjectSDF:
    """A 1 m x 1 m x 0.5 m box standing on the floor (top at z = 0.5)."""
    b = trimesh.creation.box(bounds=[[0.0, 0.0, 0.0], [1.0, 1.0, 0.5]])
    return ObjectSDF.from_mesh(b.vertices, b.faces)


def sunk_body(depths: list[float]) -> np.ndarray:
    """(T, 200, 3): 100 'sole' points on a 10 x 10 grid over the box centre sunk ``depth``
    below its top, plus 100 points high above it."""
    g = np.stack(np.meshgrid(np.linspace(0.3, 0.7, 10), np.linspace(0.3, 0.7, 10)), -1).reshape(-1, 2)
    frames = []
    for d in depths:
        low = np.column_stack([g, np.full(100, 0.5 - d)])
        high = np.column_stack([g, np.full(100, 1.5)])
        frames.append(np.concatenate([low, high]))
    return np.stack(frames)


def test_penetration_of_a_body_sunk_into_a_box():
    sdf = box_sdf()
    v = sunk_body([0.05])
    assert penetration_per_frame(v, sdf) == pytest.approx([100 * 0.05])
    out = interaction_penetration(sunk_body([0.0, 0.02, 0.05, -0.1]), sdf)  # -0.1: hovering
    assert out["pene_mean"] == pytest.approx((0 + 2 + 5 + 0) / 4)
    assert out["pene_max"] == pytest.approx(5.0)


def test_interaction_metrics_bundle():
    v = sunk_body([0.01] * 45)
    j = still_joints(45)
    j[:, 0] = [0.5, 0.5, 0.6]
    m = interaction_metrics(j, v, box_sdf(), goal=(0.5, 0.5, 0.5))
    assert m["time"] == pytest.approx(1.5) and m["pene_mean"] == pytest.approx(1.0) and m["pene_max"] == pytest.approx(1.0)
    assert m["goal_dist"] == pytest.approx(0.1) and m["contact"] == pytest.approx(1.0)
    assert m["last_xy_dist"] == pytest.approx(0.0)  # right above the goal: on the seat
    j[-1, 0] = [0.53, 0.46, 0.6]
    assert interaction_metrics(j, v, box_sdf(), goal=(0.5, 0.5, 0.5))["last_xy_dist"] == pytest.approx(0.05)
    seat = np.array([[0.0, 0.0], [0.52, 0.0], [0.52, 1.0], [0.0, 1.0]])
    assert interaction_metrics(j, v, box_sdf(), surface=seat)["surface_dist"] == pytest.approx(0.01)  # 1 cm past its edge
    assert "surface_dist" not in interaction_metrics(j, v, box_sdf())


def test_distance_to_polygon():
    tri = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    assert distance_to_polygon((0.2, 0.2), tri) == 0.0  # inside
    assert distance_to_polygon((0.5, -0.3), tri) == pytest.approx(0.3)  # below the bottom edge
    assert distance_to_polygon((-0.3, -0.4), tri) == pytest.approx(0.5)  # nearest the corner
    assert distance_to_polygon((1.0, 1.0), tri) == pytest.approx(np.sqrt(0.5))  # beyond the hypotenuse
    with pytest.raises(ValueRangeError):
        distance_to_polygon((0, 0), tri[:2])


# --------------------------------------------------------------------------- prediction
def test_prediction_metrics_of_an_offset_prediction():
    rng = np.random.default_rng(1)
    gt_j = np.cumsum(rng.normal(0, 0.01, (30, 55, 3)), axis=0)
    gt_v = np.cumsum(rng.normal(0, 0.01, (30, 300, 3)), axis=0)
    off = np.array([0.06, 0.0, 0.08])  # 0.1 m
    m = prediction_metrics(gt_j + off, gt_j, gt_v + off, gt_v)
    assert m["mpjpe"] == pytest.approx(0.1) and m["mpvpe"] == pytest.approx(0.1) and m["goal_dist"] == pytest.approx(0.1)
    assert m["static_goal_dist"] == pytest.approx(np.linalg.norm(gt_j[-1, 0] - gt_j[0, 0]))
    # MPJPE counts only the 22 body joints
    noisy = gt_j.copy()
    noisy[:, 22:] += 5.0
    assert mpjpe(noisy, gt_j) == pytest.approx(0.0)
    assert mpvpe(gt_v, gt_v) == 0.0
    with pytest.raises(ValueRangeError):
        mpjpe(gt_j[:29], gt_j)


# --------------------------------------------------------------------------- aggregation
def test_mean_and_best_aggregation():
    samples = [
        {"contact": 0.9, "pene": 0.85, "min_dist": 0.10},
        {"contact": 0.8, "pene": 0.99, "min_dist": 0.30},  # best of episode a: 1.79
        {"contact": 0.5, "pene": 0.50, "min_dist": 0.05},
        {"contact": 0.7, "pene": 0.70, "min_dist": 0.20},  # episode b (only one kept)
    ]
    ids = ["a", "a", "a", "b"]
    mean = aggregate(samples, ids, "mean")
    assert mean["metrics"]["min_dist"] == pytest.approx(0.1625) and mean["aggregation"] == "mean"
    assert mean["num_samples"] == 4 and mean["num_episodes"] == 2
    best = aggregate(samples, ids, "best", LOCOMOTION_SELECTION)
    assert best["selected"] == [1, 3]
    assert best["metrics"] == pytest.approx({"contact": 0.75, "pene": 0.845, "min_dist": 0.25})
    assert "contact + pene" in best["selection"]
    inter = [{"pene_mean": 2.0, "pene_max": 3.0}, {"pene_mean": 1.0, "pene_max": 9.0}, {"pene_mean": 1.5, "pene_max": 1.5}]
    assert select_best(inter, ["x"] * 3, INTERACTION_SELECTION) == [1]
    with pytest.raises(ValueRangeError):
        aggregate(samples, ids, "best")  # no rule
    with pytest.raises(ValueRangeError):
        aggregate(samples, ids, "median")


def test_metric_config_defaults_are_the_official_ones():
    c = MetricConfig()
    assert (c.fps, c.contact_speed, c.contact_height, c.success_dist, c.group_size) == (30.0, 0.075, 0.05, 0.2, 10)


# --------------------------------------------------------------------------- through the real body model
@pytest.fixture(scope="module")
def body():
    torch = pytest.importorskip("torch")
    from ssomotion.body import default_body_model
    from ssomotion.body.poses import named_pose

    model = default_body_model()
    p = torch.as_tensor(named_pose("stand", model))[None].repeat(30, 1)
    with torch.no_grad():
        out = model(p)
    return out.joints.numpy().astype(np.float64), out.vertices.numpy().astype(np.float64)


def test_real_body_standing_still(body):
    joints, verts = body
    assert contact_score(joints) == pytest.approx(1.0)
    walking = sliding(joints, (1.0, 0, 0))
    assert contact_score(walking) == pytest.approx(math.exp(-(1 - 0.075)), rel=1e-6)
    out = locomotion_penetration(verts, lambda xy: np.linalg.norm(xy, axis=1) < 5.0, joints)
    assert out == {"pene": 1.0, "pene_all": 1.0, "pene_foot": 1.0}
    half = locomotion_penetration(verts, lambda xy: xy[:, 0] < 0.0)  # the body's plane of symmetry
    assert 0.3 < half["pene"] < 0.7 and half["pene_all"] == 0.0


def test_real_body_sunk_into_a_box(body):
    _, verts = body
    b = trimesh.creation.box(bounds=[[-2.0, -2.0, -1.0], [2.0, 2.0, 0.3]])  # top 0.3 m above the floor
    sdf = ObjectSDF.from_mesh(b.vertices, b.faces)
    z = verts[0, :, 2]
    expected = np.clip(0.3 - z, 0.0, None).sum()
    assert expected > 10  # the legs are in it
    assert penetration_per_frame(verts[:3], sdf) == pytest.approx([expected] * 3, rel=1e-6)


def test_locomotion_penetration_on_the_navigation_tight_map(body):
    nav = pytest.importorskip("ssomotion.synthesis.navigation")
    from ssomotion.evaluation.walkability import FootprintWalkable
    from ssomotion.occupancy import voxelize
    from ssomotion.scene.rooms import demo_room

    scene = demo_room()
    tight = nav.WalkableMap.from_occupancy(voxelize(scene), "tight")
    joints, verts = body
    free = np.array([0.0, -1.5, 0.0])  # the open strip through the middle of the room
    assert FootprintWalkable.of(scene, 0.5)(free[None, :2])[0]
    assert locomotion_penetration(verts + free, tight)["pene"] == 1.0  # an object with is_walkable
    bed = np.array([2.05, 1.2, 0.0])  # standing in the bed's footprint
    assert locomotion_penetration(verts + bed, tight) == {"pene": 0.0, "pene_all": 0.0}
