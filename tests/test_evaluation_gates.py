"""The whole-motion gates: their episodes, their per-sample figures and their scoring."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from ssomotion.body.model import default_body_model
from ssomotion.body.poses import named_pose, upright_orient
from ssomotion.evaluation import whole_motion as wm
from ssomotion.evaluation.gates import APPROACHES, GATES, Gate, check_gates, gate_episodes, gates_markdown
from ssomotion.occupancy.voxelizer import voxelize
from ssomotion.penetration import PenetrationMeasure
from ssomotion.scene.rooms import DEMO_STAND_POSE, demo_room


@pytest.fixture(scope="module")
def body():
    return default_body_model()


@pytest.fixture(scope="module")
def sets(tmp_path_factory):
    return gate_episodes(rooms=1, prox_rooms=1, room_dir=tmp_path_factory.mktemp("gate_rooms"))


# --------------------------------------------------------------------------- episodes
@pytest.mark.slow
def test_gate_episodes_cover_every_kind_of_room_and_approach(sets, tmp_path):
    again = gate_episodes(rooms=1, prox_rooms=1, room_dir=tmp_path)
    assert all(sets[t].digest != "" for t in sets)
    assert [e.id for e in sets["sit"]] == [e.id for e in again["sit"]]
    kinds = {e.scene.kind for t in ("sit", "lie") for e in sets[t]}
    assert kinds == {"demo_room", "cluttered_room", "single_object", "file"}
    ids = [e.id for e in sets["sit"]]
    assert {i.rsplit("-", 1)[1] for i in ids} == set(APPROACHES)
    assert {e.category for e in sets["sit"]} >= {"sofa", "stool", "chair"}
    assert len(sets["lie"]) >= 2 and len(sets["locomotion"]) >= 8


def test_sit_starts_lie_in_their_approach_sector(sets):
    for e in sets["sit"]:
        lo, hi = APPROACHES[e.id.rsplit("-", 1)[1]]
        away = np.asarray(e.start) - np.asarray(e.target[:2])
        ang = wm.angle_between(away, e.facing)
        assert lo - 1e-6 <= ang <= hi + 1e-6, (e.id, ang)
        assert np.linalg.norm(away) >= 1.5 - 1e-6


def test_prox_file_rooms_have_labels_only_and_keep_their_ground_truth(sets):
    from ssomotion.scene.loaders import load_scene

    file_eps = [e for t in ("sit", "lie") for e in sets[t] if e.scene.kind == "file"]
    assert file_eps and all(e.instance == -1 and e.polygon is not None for e in file_eps)
    scene = load_scene(file_eps[0].scene.path)
    assert scene.objects == () and scene.instance_ids is None
    assert all(e.category in scene.vocabulary.names for e in file_eps)
    assert all(e.facing is not None for e in file_eps if e.action == "sit")


# --------------------------------------------------------------------------- checks
def test_each_sample_gates_fail_on_one_bad_sample_and_share_gates_allow_some():
    samples = {"sit": [{"facing_err": 5.0, "timeout": 0.0, "task_time": 3.0, "pelvis_height": 0.1},
                       {"facing_err": 35.0, "timeout": 1.0, "task_time": 4.4, "pelvis_height": 0.3}]
               + [{"facing_err": 1.0, "timeout": 0.0, "task_time": 3.5, "pelvis_height": 0.12}] * 18}
    rows = {r["metric"]: r for r in check_gates(samples) if r["task"] == "sit"}
    assert rows["facing_err"]["passed"] is False and rows["facing_err"]["value"] == 35.0
    assert rows["facing_err"]["share"] == pytest.approx(19 / 20)
    assert rows["timeout"]["passed"] is True  # 95 % without a timeout is enough
    assert rows["task_time"]["passed"] is True and rows["task_time"]["value"] == pytest.approx((3 + 4.4 + 18 * 3.5) / 20)
    assert rows["pelvis_height"]["passed"] is False and rows["pelvis_height"]["value"] == 0.3
    assert rows["over_surface"]["passed"] is None and rows["over_surface"]["n"] == 0
    table = gates_markdown(check_gates(samples), "## gates")
    assert table.count("\n| ") == len(GATES) + 1 and "**no**" in table and "95 % of 20" in table


def test_gate_rules_read_as_they_check():
    g = Gate("sit", "pelvis_height", "in", 0.05, "x", high=0.25)
    assert g.ok(np.array([0.04, 0.05, 0.25, 0.26])).tolist() == [False, True, True, False]
    assert "every sample" in g.rule()
    assert "95 % of samples" in Gate("sit", "timeout", "<=", 0, "x", share=0.95).rule()


# --------------------------------------------------------------------------- figures
def _posed(body, params):
    with torch.no_grad():
        out = body(torch.as_tensor(np.asarray(params, np.float32)))
    return out.joints.numpy().astype(np.float64), out.vertices.numpy().astype(np.float64)


def _stand(body, x, y, heading_deg=0.0, floor=0.0):
    p = named_pose("stand", body)
    p[:3] = upright_orient(math.radians(heading_deg))
    j, v = _posed(body, p[None])
    p[66:] += np.array([x - j[0, 0, 0], y - j[0, 0, 1], floor - v[0, :, 2].min()], np.float32)
    return p


def test_facing_follows_the_heading(body):
    for h in (0.0, 90.0, -135.0):
        j, _ = _posed(body, _stand(body, 0, 0, h)[None])
        f = wm.facing(j[0])
        assert wm.angle_between(f, (math.cos(math.radians(h + 90)), math.sin(math.radians(h + 90)))) < 5.0


def test_lean_back_reads_the_trunk_angle_in_the_facing_plane(body):
    """Standing reads about 0; the trunk turned 30 degrees back reads 30 more, forward 30
    less, sideways about the same (only leaning back is falling back)."""
    from scipy.spatial.transform import Rotation

    from ssomotion.body.skeleton import NECK, PELVIS

    j, _ = _posed(body, _stand(body, 0, 0, 0.0)[None])
    j = j[0].astype(np.float64)
    base = float(wm.lean_back(j))
    assert abs(base) < 5.0
    f = np.array([*wm.facing(j), 0.0])
    back_axis = np.cross([0.0, 0.0, 1.0], -f)  # turning about it takes the trunk towards -facing

    def turned(axis, deg):
        k = j.copy()
        k[NECK] = j[PELVIS] + Rotation.from_rotvec(math.radians(deg) * axis).apply(j[NECK] - j[PELVIS])
        return float(wm.lean_back(k))

    assert turned(back_axis, 30.0) == pytest.approx(base + 30.0, abs=0.5)
    assert turned(back_axis, -30.0) == pytest.approx(base - 30.0, abs=0.5)
    assert turned(f, 30.0) == pytest.approx(base, abs=3.0)


@pytest.fixture(scope="module")
def demo():
    scene = demo_room()
    occ = voxelize(scene)
    return scene, PenetrationMeasure.of_scene(occ, scene)


@pytest.mark.slow
def test_every_frame_figures_catch_one_bad_frame(body, demo):
    """A slow walk with one frame dropped 0.4 m under the floor: its depth, speed and
    acceleration are the bad frame's, not a mean."""
    _, m = demo
    x, y, _ = DEMO_STAND_POSE
    frames = np.stack([_stand(body, x + 0.03 * k, y) for k in range(20)])
    j, v = _posed(body, frames)
    clean = wm.locomotion_figures(j, v, measure=m, fps=30)
    assert clean["depth_floor"] <= 0.01 and clean["depth_objects"] <= 0.01
    assert clean["speed_max"] == pytest.approx(0.9, abs=0.01) and clean["timeout"] == 0.0
    frames[10, 68] -= 0.4
    j, v = _posed(body, frames)
    bad = wm.locomotion_figures(j, v, wm.SampleInfo(timed_out=True), measure=m, fps=30)
    assert bad["depth_floor"] == pytest.approx(0.4, abs=0.01)
    assert bad["speed_max"] > 10 and bad["acc_max"] > 300 and bad["timeout"] == 1.0


def test_foot_speed_catches_a_foot_that_jumps_between_two_frames(body, demo):
    """A slow walk whose left leg swings 60 degrees forward in one frame and back in the
    next: the pelvis keeps its pace (speed 0.9 m/s) while a foot crosses the floor at well
    over the 7 m/s bound; the clean walk's feet move with the pelvis."""
    _, m = demo
    x, y, _ = DEMO_STAND_POSE
    frames = np.stack([_stand(body, x + 0.03 * k, y) for k in range(20)])
    j, v = _posed(body, frames)
    clean = wm.locomotion_figures(j, v, measure=m, fps=30)
    assert clean["foot_speed_max"] == pytest.approx(0.9, abs=0.05)
    frames[10, 3] -= np.radians(60.0)  # left hip (joint 1) flexed: the foot kicks forward
    j, v = _posed(body, frames)
    bad = wm.locomotion_figures(j, v, measure=m, fps=30)
    assert bad["speed_max"] == pytest.approx(0.9, abs=0.01) and bad["foot_speed_max"] > 7.0
    (gate,) = [g for g in GATES if g.task == "locomotion" and g.metric == "foot_speed_max"]
    assert not gate.ok(np.array([bad["foot_speed_max"]]))[0] and gate.ok(np.array([clean["foot_speed_max"]]))[0]


@pytest.mark.slow
def test_sit_figures_of_a_seated_body(body, demo):
    scene, m = demo
    sofa = next(o for o in scene.objects if o.category == "sofa")
    seat = next(s for s in sofa.surfaces if s["kind"] == "seat")
    front = np.asarray(seat["front"], float)
    centre = np.asarray(seat["polygon"], float).mean(0)
    p = named_pose("sit", body)
    p[:3] = upright_orient(math.atan2(front[1], front[0]) - math.pi / 2)
    j, v = _posed(body, p[None])
    p[66:] += np.array([centre[0] - j[0, 0, 0], centre[1] - j[0, 0, 1], seat["height"] + 0.11 - j[0, 0, 2]], np.float32)
    stand = _stand(body, centre[0] + 0.8 * front[0], centre[1] + 0.8 * front[1], math.degrees(math.atan2(-front[1], -front[0])) - 90)
    frames = np.stack([stand] * 10 + [p] * 50)
    j, v = _posed(body, frames)
    surface = wm.Surface(np.asarray(seat["polygon"], float), float(seat["height"]), front)
    info = wm.SampleInfo(False, ("walk",) * 10 + ("sit",) * 50)
    f = wm.interaction_figures("sit", j, v, info, measure=m, fps=30, surface=surface)
    assert f["facing_err"] < 5 and f["over_surface"] == 1.0 and f["pelvis_height"] == pytest.approx(0.11, abs=1e-3)
    assert f["task_time"] == pytest.approx(50 / 30)
    # turned round, it faces the back-rest: the gate sees it
    p2 = p.copy()
    p2[:3] = upright_orient(math.atan2(front[1], front[0]) + math.pi / 2)
    j2, v2 = _posed(body, np.stack([p2] * 3))
    assert wm.interaction_figures("sit", j2, v2, measure=m, fps=30, surface=surface)["facing_err"] > 160


def test_paper_metrics_are_the_same_with_the_figures_beside_them(body, demo):
    from ssomotion.evaluation.metrics import DEFAULT_METRICS
    from ssomotion.evaluation.scoring import Sample, score_interaction
    from functools import partial

    scene, m = demo
    sofa = next(o for o in scene.objects if o.category == "sofa")
    seat = next(s for s in sofa.surfaces if s["kind"] == "seat")
    x, y, _ = DEMO_STAND_POSE
    frames = np.stack([_stand(body, x + 0.03 * k, y) for k in range(12)])
    sdf = lambda p: np.full(len(np.asarray(p).reshape(-1, 3)), 1.0)  # noqa: E731
    goal = (*np.asarray(seat["polygon"]).mean(0), seat["height"])
    plain = score_interaction(body, Sample(frames), sdf, goal, DEFAULT_METRICS).metrics
    figures = partial(wm.interaction_figures, "sit", measure=m, fps=30, surface=None)
    both = score_interaction(body, Sample(frames), sdf, goal, DEFAULT_METRICS, figures=figures).metrics
    assert {k: both[k] for k in plain} == plain and "depth_floor" in both and "speed_max" in both


# --------------------------------------------------------------------------- the command
@pytest.mark.slow
def test_evaluate_gates_command_writes_the_gate_table(tmp_path, capsys, tiny_ckpt):
    """`ssomotion evaluate gates` runs walks, sits and lie-downs in every kind of gate room
    and scores every sample (a random tiny model fails: exit code 1, and says which)."""
    from ssomotion.cli import main

    ckpt = tiny_ckpt
    out = tmp_path / "gates"
    code = main(["evaluate", "gates", "--rooms", "0", "--prox-rooms", "1", "--episodes", "1", "--samples", "1",
                 "--steps", "2", "--extra-rounds", "0", "--checkpoint", str(ckpt), "--quiet", "-o", str(out)])
    text = capsys.readouterr().out
    data = json.loads((out / "gates.json").read_text())
    assert code == (0 if data["passed"] else 1) and data["rooms"] == 1 + 0 + 5 + 1
    assert {(r["task"], r["metric"]) for r in data["gates"]} == {(g.task, g.metric) for g in GATES}
    got = {(r["task"], r["metric"]): r for r in data["gates"]}
    for task in ("locomotion", "sit", "lie"):
        for metric in ("depth_objects", "depth_floor", "speed_max", "acc_max", "foot_speed_max", "timeout"):
            assert got[(task, metric)]["value"] is not None and got[(task, metric)]["n"] == 1
    assert (out / "gates.md").read_text() in text and (out / "results.json").is_file()
    assert list((out / "gate_rooms" / "prox" / "scenes_semantics").glob("*_withlabels.ply"))


def test_flat_feet_are_read_from_the_lowest_heights():
    """A foot is flat where its ankle and toe base are within 2 cm of their lowest: a heel
    lifted 10 cm is not; one frame dipping 5 cm under the floor becomes the lowest and
    hides the other frames (why the refinement reads a standing body's heights instead)."""
    from ssomotion.data.checks import flat_feet

    j = np.zeros((10, 22, 3))
    j[:, [7, 8], 2], j[:, [10, 11], 2] = 0.08, 0.02
    j[5:, 8, 2] += 0.1  # the right foot lifts its heel from frame 5 on
    assert flat_feet(j).tolist() == [[True, True]] * 5 + [[True, False]] * 5
    dipped = j.copy()
    dipped[3, [7, 10], 2] -= 0.05
    assert flat_feet(dipped)[:, 0].tolist() == [False] * 3 + [True] + [False] * 6


def test_foot_slide_counts_gliding_flat_feet_not_steps(demo):
    """A planted foot that glides 0.3 m scores 0.3; the same distance covered by a step
    (lift, move, land) scores nothing; the sit figures carry it from the arrival on."""
    from ssomotion.data.checks import foot_slide

    t = np.linspace(0.0, 1.0, 31)
    j = np.zeros((31, 22, 3))
    j[:, [7, 8], 2], j[:, [10, 11], 2] = 0.08, 0.02  # ankles and toe bases at rest height
    j[:, [8, 11], 0] = 0.2  # the right foot stands beside
    glide = j.copy()
    glide[:, [7, 10], 1] = 0.3 * t[:, None]
    assert foot_slide(glide) == pytest.approx(0.3)
    step = glide.copy()
    step[1:-1, [7, 10], 2] += 0.05  # lifted between the first and the last frame
    assert foot_slide(step) == 0.0
    assert foot_slide(j) == 0.0
    acts = ("walk",) * 10 + ("sit",) * 21
    moving = glide.copy()
    moving[:10, [7, 10], 1] = 0.0
    moving[10:, [7, 10], 1] = np.linspace(0.0, 0.2, 21)[:, None]  # glides 0.2 m in the sit frames only
    verts = np.zeros((31, 4, 3)) + [0.0, 0.0, 0.5]
    f = wm.interaction_figures("sit", moving, verts, wm.SampleInfo(actions=acts), measure=demo[1], fps=30, surface=None)
    assert f["foot_slide"] == pytest.approx(0.2)
    (gate,) = [g for g in GATES if g.metric == "foot_slide"]
    assert gate.task == "sit" and not gate.ok(np.array([0.3]))[0] and gate.ok(np.array([0.01]))[0]
