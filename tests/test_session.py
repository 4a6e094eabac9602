"""The viewer's GUI-free Session: scenes, start pose and live maps, motion playback, picking,
click-vs-drag, errors, the rollout event protocol. No Qt, no window."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ssomotion.occupancy.triplane import PLANES
from ssomotion.scene.rooms import DEMO_STAND_POSE, cluttered_room
from ssomotion.semantics.vocab import GLOBAL
from ssomotion.synthesis.events import (
    DenoiseStepEvent, Finished, PathPlanned, RolloutResult, RoundDone, RoundStarted, TaskSwitched,
)
from viewer.body import CapsulePoser
from ssomotion.body.heading import heading_of_orient
from viewer.geometry import FLOOR_LABELS, display_mesh, ui_heading_toward, sensor_box_corners
from viewer.maps import pixel_info, plane_image
from viewer.motion import load_motion
from viewer.picking import FLOOR, OBJECT, STRUCTURE, floor_height
from viewer.session import (
    NEEDS_CHECKPOINT,
    Change,
    ClickTracker,
    Session,
    find_rollout_backend,
)

DOWN = (0.0, 0.0, -1.0)


@pytest.fixture(scope="module")
def demo_prepared():
    """The demo room prepared once (voxelising takes a second)."""
    from viewer.session import prepare_scene

    return prepare_scene(None)


@pytest.fixture
def session(demo_prepared) -> Session:
    s = Session(body=CapsulePoser("tests"))
    s.apply_scene(demo_prepared)
    return s


def record(session: Session) -> list[Change]:
    seen: list[Change] = []
    session.subscribe(seen.append)
    return seen


def write_walk(path, body, n=40, x0=-0.3, x1=0.5, y=-0.25, fps=30.0, joints=True):
    """A motion file: standing frames along a straight line in +x, facing +x."""
    xs = np.linspace(x0, x1, n)
    params = np.stack([body.stand_params(x, y, 0.0, -90.0) for x in xs])
    arrays = dict(params=params, fps=np.float64(fps), action=np.array("walk"), instruction=np.array("walk east"))
    if joints:
        arrays["joints"] = body.joints(params)
    np.savez(path, **arrays)
    return xs


# --------------------------------------------------------------------------- scene + maps
@pytest.mark.slow
def test_demo_scene_loads_with_start_and_maps(session):
    assert session.scene_name == "demo_room"
    assert session.mesh is not None and len(session.mesh.faces) == len(session.scene.faces)
    assert len(session.occupancy) > 10_000
    x, y, h = DEMO_STAND_POSE
    assert (session.start.x, session.start.y, session.start.heading_deg) == pytest.approx((x, y, h))
    assert session.start.floor_z == pytest.approx(0.0, abs=1e-6)
    maps = session.maps
    assert set(maps.planes) == set(PLANES)
    for p in ("neg_x", "pos_x", "neg_y", "pos_y"):
        assert maps[p].depth.shape == (81, 101) and maps[p].rgb.shape == (81, 101, 3) and maps[p].label.shape == (81, 101)
    for p in ("down", "up"):
        assert maps[p].depth.shape == (101, 101) and maps[p].label.dtype == np.int32
    assert (maps["down"].label > 0).mean() > 0.9  # the floor is under the body


def test_set_start_updates_maps_once_per_frame(session):
    before = session.maps
    seen = record(session)
    assert session.set_start(0.0, 0.5, 90.0)
    assert Change.START in seen and Change.FRAME in seen
    n = session.maps_computed
    maps = session.maps
    assert session.maps is maps and session.maps_computed == n + 1  # cached per frame
    assert maps.frame.pelvis[:2] == pytest.approx((0.0, 0.5))
    assert maps.frame.heading_deg == pytest.approx(90.0)
    assert not maps.equals(before)
    assert session.rotate_start(-95.0) and session.start.heading_deg == pytest.approx(-5.0)
    assert session.rotate_start(-180.0) and session.start.heading_deg == pytest.approx(175.0)
    assert session.aim_start((1.0, 0.5)) and session.start.heading_deg == pytest.approx(-90.0)


def test_body_frame_and_sensor_box_follow_the_start(session):
    session.set_start(0.2, -0.1, 30.0)
    st = session.body_state
    assert st.standin
    assert st.frame.pelvis == pytest.approx((0.2, -0.1, CapsulePoser.pelvis_height), abs=1e-5)
    assert st.frame.heading_deg == pytest.approx(30.0, abs=1e-4)
    corners = sensor_box_corners(session.current_frame)
    assert np.ptp(corners[:, 2]) == pytest.approx(3.2)
    assert np.linalg.norm(corners[1] - corners[0]) == pytest.approx(4.0)


def test_penetration_of_the_start_pose(session):
    session.set_start(-0.3, -0.25, 0.0)  # free floor: soles rest on the floor, no penetration
    st = session.body_state
    assert st.penetrating.sum() == 0 and st.depths.count("objects") == st.depths.count("floor") == 0
    session.set_start(-1.70, 1.95, 0.0)  # standing in the sofa
    st = session.body_state
    assert st.depths.count("objects") > 10 and st.depths.count("floor") == 0
    assert st.penetrating.sum() == st.depths.count("objects")
    assert session.penetration_kind == "mesh distance" and session.penetration_note == ""
    assert (st.depth[st.penetrating] > 0.01).all() and (st.depth[~st.penetrating] <= 0.01).all()
    assert "furniture" in st.depths.summary() and "floor 0" in st.depths.summary()


def test_the_start_stands_on_the_measure_floor_in_an_sso_only_scene(tmp_path, session):
    """An SSO's floor voxels are 4 cm thick: the picker finds their top, the measure's floor
    is their centre. The start stands on the measure's floor, so it reads clean, and a body
    2 cm lower (on the voxel bottom) reads as in the floor."""
    sso = tmp_path / "room_sso.npz"
    session.occupancy.save(sso)
    assert session.load_scene(sso), session.status
    floor = session.prepared.measure.floor
    assert floor.source == "floor voxels" and session.penetration_kind == "SSO voxels"
    assert session.start.floor_z == pytest.approx(floor.height, abs=1e-6)
    top = floor_height(session.prepared.picker, session.start.x, session.start.y, 3.0, 0.0)
    assert top == pytest.approx(floor.height + session.occupancy.voxel_size / 2, abs=1e-6)  # the picker's floor
    assert session.body_state.penetrating.sum() == 0
    session.set_start(session.start.x + 0.3, session.start.y)  # moving keeps it on the measure's floor
    assert session.start.floor_z == pytest.approx(floor.height, abs=1e-6)
    assert session.body_state.penetrating.sum() == 0


def test_sso_only_scene(tmp_path, session):
    sso = tmp_path / "room_sso.npz"
    session.occupancy.save(sso)
    assert session.load_scene(sso), session.status
    assert session.mesh is None and session.scene is None and len(session.occupancy) > 0
    hit = session.pick((-2.25, -0.25, 3.0), DOWN)
    assert hit is not None and hit.label_name == "chair" and hit.kind == OBJECT
    assert session.maps["down"].label.shape == (101, 101)


def test_decimated_preview_keeps_labels():
    from ssomotion.scene.rooms import demo_room

    scene = demo_room()
    mesh = display_mesh(scene, max_faces=1000, preview_faces=600)
    assert mesh.decimated_from == len(scene.faces)
    assert len(mesh.faces) < 1000
    assert set(np.unique(mesh.face_labels)) <= set(np.unique(scene.face_label_array()))
    assert (mesh.face_instances >= 0).any()


def test_the_default_start_is_free():
    """The viewer's default start (the library's standing_spot, as synthesize picks it)
    leaves a standing body room: nothing but floor within 0.25 m."""
    # from the submodule: once it is imported, the package attribute `voxelize` is the module, not the function
    from ssomotion.occupancy.voxelizer import voxelize
    from ssomotion.synthesis.navigation import standing_spot

    occ = voxelize(cluttered_room(3))
    x, y = standing_spot(occ)
    centres = occ.centers()
    near = (np.hypot(centres[:, 0] - x, centres[:, 1] - y) < 0.25) & (centres[:, 2] > 0.15) & (centres[:, 2] < 1.7)
    assert not near.any()


@pytest.mark.slow
def test_the_viewer_starts_where_synthesize_does_in_scene_files(tmp_path):
    """One default start: for the demo room written as a PROX file and a cluttered room in
    ssomotion's own format, the viewer's start is `ssomotion synthesize`'s
    (`api.default_start`). (The viewer had its own rule, by the scene's generator tag, which a
    PROX file does not keep: the demo room from its PROX file started at the free spot nearest
    the centre in the viewer, at the stand pose in synthesize.)"""
    from ssomotion.body.model import default_body_model
    from ssomotion.scene.loaders import save_prox, save_scene
    from ssomotion.scene.rooms import demo_room
    from ssomotion.synthesis import api
    from viewer.session import prepare_scene

    body = default_body_model()
    files = (save_prox(demo_room(), tmp_path / "prox", "demo_room"), save_scene(cluttered_room(3), tmp_path / "room_3.ply"))
    for path in files:
        start = prepare_scene(path).start
        want = api.default_start(api.prepare_scene(path, "auto", body))
        assert (start.x, start.y, start.heading_deg) == pytest.approx(want, abs=1e-9), path.name
    assert want != pytest.approx(DEMO_STAND_POSE)  # the cluttered room's is its own


def test_vertex_normals_point_out_of_a_sphere_and_fill_in_place():
    """The body's per-frame normals (area-weighted): on an icosphere they are the radial
    directions; with ``out`` the given array is filled."""
    import trimesh

    from viewer.renderables import vertex_normals

    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.7)
    v = np.asarray(sphere.vertices, np.float32) + np.float32([1.0, -2.0, 0.5])
    n = vertex_normals(v, sphere.faces)
    radial = np.asarray(sphere.vertices) / np.linalg.norm(sphere.vertices, axis=1, keepdims=True)
    assert n.dtype == np.float32 and n.shape == v.shape
    assert np.linalg.norm(n, axis=1) == pytest.approx(1.0, abs=1e-6)
    assert (n * radial).sum(1).min() > 0.995
    out = np.zeros_like(n)
    assert vertex_normals(v, sphere.faces, out=out) is out and np.array_equal(out, n)


# --------------------------------------------------------------------------- motion playback
def test_motion_seek_play_loop(tmp_path, session):
    xs = write_walk(tmp_path / "walk.npz", session.body, n=40)
    seen = record(session)
    assert session.load_motion(tmp_path / "walk.npz"), session.status
    assert Change.MOTION in seen and session.num_frames == 40 and session.showing == "motion"
    assert session.motion.meta["action"] == "walk"
    assert session.seek(10)
    assert session.body_state.frame.pelvis[0] == pytest.approx(xs[10], abs=1e-4)
    assert session.current_frame.heading_deg == pytest.approx(-90.0, abs=1e-3)
    assert session.maps.frame.pelvis[0] == pytest.approx(xs[10], abs=1e-4)
    assert session.step(1) and session.frame_index == 11
    assert session.step(-2) and session.frame_index == 9
    # playback: 0.5 s at 30 fps = 15 frames
    assert session.play() and session.playing
    session.advance(0.25)
    session.advance(0.25)
    assert session.frame_index == 24
    session.advance(1.0)  # 30 more: wraps around (loop)
    assert session.frame_index == (24 + 30) % 40 and session.playing
    session.set_loop(False)
    session.advance(5.0)
    assert session.frame_index == 39 and not session.playing
    session.seek(5)
    # no round_frames / history in the file: 30-frame rounds with 5 history frames start every 25 frames
    assert session.step_round() and session.frame_index == 25
    assert session.step_round() and session.frame_index == 39  # no loop: stops at the end
    session.set_loop(True)
    assert session.step_round() and session.frame_index == 0
    session.reset()
    assert session.frame_index == 0 and not session.playing
    tr = session.trajectory()
    assert tr.shape == (40, 3) and tr[:, 0] == pytest.approx(xs, abs=1e-4)


def test_motion_of_zero_params_and_translation_path(tmp_path, session):
    """Params of zeros + a translation path (no body pose at all) play as well."""
    t = np.linspace(0, 1, 20)
    params = np.zeros((20, 69), np.float32)
    params[:, 66] = t
    params[:, 68] = 0.9
    np.savez(tmp_path / "zeros.npz", params=params, fps=30)
    assert session.load_motion(tmp_path / "zeros.npz"), session.status
    session.seek(19)
    assert session.body_state.vertices.shape[1] == 3
    assert np.isfinite(session.current_frame.pelvis).all()
    assert session.maps is not None


def test_motion_with_the_body_model(tmp_path, demo_prepared):
    """The real BodyModel (mannequin) path."""
    from viewer.body import ModelPoser, load_body_poser

    body = load_body_poser()
    assert isinstance(body, ModelPoser), f"the viewer fell back to the stand-in: {body.describe()}"
    s = Session(body=body)
    s.apply_scene(demo_prepared)
    st = s.body_state
    assert not st.standin and st.vertices.shape[0] > 5000
    assert st.vertices[:, 2].min() == pytest.approx(0.0, abs=0.01)  # soles on the floor
    assert st.frame.heading_deg == pytest.approx(DEMO_STAND_POSE[2], abs=0.5)
    assert st.penetrating.sum() == 0
    s.set_start(-1.17, 0.93, 35.0)  # legs through the thin coffee table top: a few vertices, at most half its thickness deep
    st = s.body_state
    assert st.penetrating.sum() > 0 and st.depth.max() <= 0.025
    s.set_start(-1.70, 1.95, 0.0)  # standing in the sofa
    assert s.body_state.depths.count("objects") > 50 and s.body_state.depths.count("floor") == 0
    xs = write_walk(tmp_path / "walk.npz", body, n=12, joints=False)  # joints computed on load
    assert s.load_motion(tmp_path / "walk.npz")
    s.seek(6)
    assert s.current_frame.pelvis[0] == pytest.approx(xs[6], abs=1e-3)
    assert s.current_frame.heading_deg == pytest.approx(-90.0, abs=0.5)


# --------------------------------------------------------------------------- errors keep state
def test_bad_scene_file_keeps_the_scene(tmp_path, session):
    bad = tmp_path / "broken.ply"
    bad.write_bytes(b"ply\nformat nonsense\n")
    seen = record(session)
    assert not session.load_scene(bad)
    assert session.status.is_error and "broken.ply" in session.status.text and "kept demo_room" in session.status.text
    assert session.scene_name == "demo_room" and Change.SCENE not in seen
    assert not session.load_scene(tmp_path / "missing.obj")
    assert "missing.obj" in session.status.text and session.scene_name == "demo_room"


def test_bad_motion_file_keeps_the_motion(tmp_path, session):
    write_walk(tmp_path / "walk.npz", session.body, n=8)
    session.load_motion(tmp_path / "walk.npz")
    np.savez(tmp_path / "bad.npz", params=np.zeros((5, 12)))
    assert not session.load_motion(tmp_path / "bad.npz")
    assert session.status.is_error and "(T, 69)" in session.status.text
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    assert not session.load_motion(tmp_path / "junk.npz") and "junk.npz" in session.status.text
    assert session.num_frames == 8


def test_bad_values_are_reported(session):
    assert not session.set_start(float("nan"), 0.0)
    assert session.status.is_error and session.start.x == pytest.approx(DEMO_STAND_POSE[0])
    assert not session.set_layer("nope", True) and "nope" in session.status.text
    assert not session.set_map_mode("pos_x", "infrared")
    assert not session.set_goal((1.0, float("inf")))


# --------------------------------------------------------------------------- click vs drag
def test_click_tracker_click_and_drag():
    t = ClickTracker(tolerance_px=4)
    t.press(100, 100)
    t.move(102, 101)
    c = t.release(103, 100)
    assert c is not None and (c.x, c.y) == (103, 100) and not c.shift
    t.press(100, 100, shift=True)
    assert t.move(130, 100) and t.dragging
    assert t.release(131, 100) is None  # a drag (camera rotation) is no click
    t.press(100, 100)
    t.move(140, 100)
    assert t.release(100, 100) is None  # out and back is still a drag
    assert t.release(10, 10) is None  # release without press
    t.press(5, 5, shift=True)
    assert t.release(5, 5).shift


# --------------------------------------------------------------------------- picking
def test_pick_maps_rays_to_object_instances(session):
    scene = session.scene
    for obj in scene.objects:
        (x0, y0, _), (x1, y1, z1) = obj.bbox
        hit = session.pick(((x0 + x1) / 2, (y0 + y1) / 2, 5.0), DOWN)
        assert hit is not None, obj.category
        if hit.instance != obj.instance:  # a ray through the middle may pass between slats / legs
            continue
        assert session.target_name(hit) == f"{obj.category} #{obj.instance}"
        assert hit.kind == OBJECT and hit.point[2] <= z1 + 1e-6
    armchair = session.pick((-2.25, -0.25, 5.0), DOWN)
    assert armchair.instance == 3 and session.object_of(3).category == "armchair"
    floor = session.pick((0.1, 1.2, 5.0), DOWN)
    assert floor.kind == FLOOR and floor.instance == -1 and floor.point[2] == pytest.approx(0.0, abs=1e-6)
    # an oblique ray from a camera: it hits the sofa, the first object on its way
    origin = np.array([-1.7, -3.0, 3.0])
    target = np.array([-1.7, 2.0, 0.3])
    hit = session.pick(origin, target - origin)
    assert session.object_of(hit.instance).category == "sofa"


def test_clicks_set_goal_start_and_tasks(session):
    seen = record(session)
    r = session.click((0.1, 1.2, 5.0), DOWN)
    assert r.kind == "goal" and session.goal == pytest.approx((0.1, 1.2, 0.0), abs=1e-6) and Change.GOAL in seen
    r = session.click((0.4, -0.6, 5.0), DOWN, shift=True)
    assert r.kind == "start" and (session.start.x, session.start.y) == pytest.approx((0.4, -0.6))
    assert session.goal is not None  # the start does not move the goal
    r = session.click((2.0, 1.4, 5.0), DOWN)  # the bed
    assert r.kind == "object" and session.task is None
    opts = {o.action: o.enabled for o in r.options}
    assert opts == {"sit": True, "lie": True, "walk": True}
    assert session.choose_task("lie")
    assert session.task.action == "lie" and session.task.target == "bed #6" and session.task.instance == 6
    r = session.click((1.15, -2.06, 5.0), DOWN)  # a dining chair: no lying on it
    assert {o.action: o.enabled for o in r.options}["lie"] is False
    session.set_instruction("walk to the bed and lie down")
    assert session.instruction == "walk to the bed and lie down" and Change.INSTRUCTION in seen


def test_walls_are_ignored_and_hidden_walls_let_rays_through(session):
    origin, direction = (0.0, 0.0, 1.2), (0.0, -1.0, 0.0)  # horizontally south, into the wall
    hit = session.pick(origin, direction)
    assert hit.kind == STRUCTURE and hit.label_name == "wall"
    r = session.click(origin, direction)
    assert r.kind == "ignored" and session.goal is None
    hidden = session.mesh.wall_faces
    assert session.pick(origin, direction, hidden=hidden) is None
    # looking down through a hidden wall top reaches the floor behind it... or nothing
    hit = session.pick((0.0, -2.55, 5.0), DOWN, hidden=hidden)
    assert hit is None or hit.kind == FLOOR


# --------------------------------------------------------------------------- maps helpers
def test_plane_images_and_pixel_info(session):
    maps = session.maps
    for mode in ("rgb", "depth", "semantic"):
        img = plane_image(maps["pos_y"], mode, 2.04)
        assert img.shape == (81, 101, 3) and img.dtype == np.uint8
    info = pixel_info(maps, "down", 50, 50)
    assert info.label_name == "floor" and 0.0 < info.depth < 2.04
    assert "floor" in info.describe() and "depth" in info.describe()
    assert pixel_info(maps, "down", 500, 0) is None
    up = pixel_info(maps, "up", 50, 50)
    assert up.empty and "nothing" in up.describe()


def test_layers_and_display_options(session):
    seen = record(session)
    assert session.toggle_layer("voxels") and session.layers["voxels"]
    assert Change.LAYERS in seen
    assert session.set_scene_colors("semantic") and session.set_walls("hidden")
    assert session.set_map_mode("all", "depth") and set(session.map_modes.values()) == {"depth"}
    with pytest.raises(TypeError):
        session.layers["voxels"] = False  # read-only view; use set_layer


# --------------------------------------------------------------------------- rollouts
def test_no_checkpoint_means_disabled_with_reason(demo_prepared, tmp_path):
    missing = tmp_path / "missing.pt"
    backend, reason = find_rollout_backend(missing)
    assert backend is None and reason.startswith(NEEDS_CHECKPOINT) and "missing.pt" in reason
    session = Session(body=CapsulePoser("tests"), checkpoint=missing)
    session.apply_scene(demo_prepared)
    assert not session.can_synthesize and session.rollout_unavailable.startswith(NEEDS_CHECKPOINT)
    assert not session.start_rollout() and session.status.is_error


@pytest.mark.slow
def test_synthesis_backend_drives_the_session(demo_prepared, tmp_path, tiny_ckpt):
    """The real synthesis backend (a tiny random checkpoint) through the session protocol."""

    ckpt = tiny_ckpt
    backend, reason = find_rollout_backend(ckpt)
    assert backend is not None and reason == ""
    backend.steps = 2
    session = Session(body=CapsulePoser("tests"), checkpoint=ckpt)
    session.apply_scene(demo_prepared)
    assert session.can_synthesize
    session.set_instruction("walk to 0.5 0.4")
    assert session.start_rollout()
    events = session.step_rollout("all")
    kinds = {type(e).__name__ for e in events}
    assert {"RoundStarted", "DenoiseStepEvent", "RoundDone", "Finished"} <= kinds
    assert session.motion is not None and len(session.motion) > 30


class FakeBackend:
    """Stands in for synthesis in this test only: the library's events (in the world frame,
    one sample) of a plan whose first task is done at the start, then two rounds of 3
    denoising steps (30 new frames each) on a walk to the goal."""

    name = "fake"

    def __init__(self, body):
        self.body = body
        self.requests = []

    def __call__(self, request):
        self.requests.append(request)
        yield PathPlanned(np.array([[request.start.x, request.start.y, 0.0], [request.goal[0], request.goal[1], 0.0]]))
        yield TaskSwitched(0, 1, "reached", next_action="walk", next_target="goal")
        frames = []
        for r in range(2):
            yield RoundStarted(r, 1, "walk", None, None, frame_offset=30 * r)
            x0 = np.stack([self.body.stand_params(request.start.x + 0.01 * (30 * r + i), request.start.y, 0.0, -90.0)
                           for i in range(30)])
            for k in range(3):
                yield DenoiseStepEvent(r, k, 3, 999, np.zeros((1, 30, 69)), x0[None], None)
            frames.append(x0)
            yield RoundDone(r, 1, np.concatenate(frames)[None])
        motion = np.concatenate(frames)[None].astype(np.float32)
        yield Finished(RolloutResult(motion, np.array([60]), (("walk",) * 60,), np.ones((1, 60), np.int64), ((),), 2))


def test_rollout_event_protocol(demo_prepared):
    body = CapsulePoser("tests")
    backend = FakeBackend(body)
    s = Session(body=body, rollout_backend=backend)
    s.apply_scene(demo_prepared)
    s.set_goal((0.3, 1.5))
    s.set_instruction("walk to the window")
    assert s.can_synthesize and s.start_rollout()
    events = s.step_rollout("step")
    assert backend.requests[0].instruction == "walk to the window" and backend.requests[0].goal[:2] == (0.3, 1.5)
    assert [type(e) for e in events] == [PathPlanned, TaskSwitched, RoundStarted, DenoiseStepEvent]
    assert s.planned_path.shape == (2, 3) and s.rollout.preview_x0.shape == (30, 69) and s.rollout.step == 0
    s.step_rollout("round")
    assert s.num_frames == 30 and s.frame_index == 29 and s.rollout.preview_x0 is None
    s.step_rollout("step")
    assert s.rollout.round == 1
    s.step_rollout("all")
    assert s.rollout.finished and s.num_frames == 60
    assert s.pull_rollout("step") == []
    assert s.trajectory()[:, 0] == pytest.approx(s.start.x + 0.01 * np.arange(60), abs=1e-4)


def test_heading_helpers():
    assert ui_heading_toward((0, 0), (0, 1)) == pytest.approx(0.0)
    assert ui_heading_toward((0, 0), (-1, 0)) == pytest.approx(90.0)
    assert ui_heading_toward((0, 0), (0.001, 0)) is None
    body = CapsulePoser()
    for h in (0.0, 90.0, -135.0):
        p = body.stand_params(0, 0, 0, h)
        assert math.degrees(heading_of_orient(p[:3])) == pytest.approx(h, abs=1e-4)
    assert FLOOR_LABELS[GLOBAL.id_of("floor")] and not FLOOR_LABELS[GLOBAL.id_of("wall")]


def test_load_motion_reads_metadata(tmp_path):
    body = CapsulePoser()
    write_walk(tmp_path / "m.npz", body, n=5)
    m = load_motion(tmp_path / "m.npz")
    assert len(m) == 5 and m.fps == 30.0 and m.meta["instruction"] == "walk east" and m.joints.shape == (5, 22, 3)
    assert m.frame_action(3) == "walk"
    # the synthesis output: one action name per frame, task ids, integer fps
    params = np.load(tmp_path / "m.npz")["params"]
    np.savez(tmp_path / "synth.npz", params=params, fps=np.int64(30), action=np.array(["walk"] * 3 + ["sit"] * 2),
             task=np.array([0, 0, 0, 1, 1]), scene=np.array("demo_room"), seed=np.int64(0), checkpoint=np.array(""))
    m = load_motion(tmp_path / "synth.npz")
    assert m.fps == 30.0 and m.frame_action(0) == "walk" and m.frame_action(4) == "sit" and m.meta["task"] == [0, 0, 0, 1, 1]


def test_step_round_uses_the_round_length_of_the_motion_file(tmp_path, session):
    """``round_frames`` / ``history`` written by synthesis set where "step round" stops."""
    write_walk(tmp_path / "plain.npz", session.body, n=70)
    arrays = dict(np.load(tmp_path / "plain.npz"))
    np.savez(tmp_path / "rounds.npz", **arrays, round_frames=np.int64(20), history=np.int64(4))
    m = load_motion(tmp_path / "rounds.npz")
    assert (m.round_frames, m.history, m.round_stride) == (20, 4, 16)
    assert [m.round_start(k) for k in range(4)] == [0, 16, 32, 48] and m.round_of(40) == 2 and m.num_rounds == 5
    assert session.load_motion(tmp_path / "rounds.npz")
    session.set_loop(False)
    stops = []
    while session.step_round() and session.frame_index not in stops:
        stops.append(session.frame_index)
    assert stops == [16, 32, 48, 64, 69]  # the last round, then the end of the motion
    # defaults when absent; nonsense rejected with the file named
    d = load_motion(tmp_path / "plain.npz")
    assert (d.round_frames, d.history, d.round_stride) == (30, 5, 25)
    for bad in (dict(round_frames=np.int64(5), history=np.int64(5)), dict(round_frames=np.array([30, 30])),
                dict(history=np.float64(2.5))):
        np.savez(tmp_path / "bad.npz", **arrays, **bad)
        assert not session.load_motion(tmp_path / "bad.npz")
        assert session.status.is_error and "bad.npz" in session.status.text
    assert session.motion.source.name == "rounds.npz"  # kept


def bed_motion(body, n=31, grazing=8, worst=20):
    """A body standing on free floor beside the bed (x 1.2 .. 2.9 m) except in two frames:
    ``grazing`` touches the bed's edge (a few vertices inside), ``worst`` stands in it."""
    xs = np.full(n, 0.3)
    xs[grazing], xs[worst] = 1.1, 1.6
    return np.stack([body.stand_params(x, 1.4, 0.0, -90.0) for x in xs]).astype(np.float32)


def test_penetration_profile_lists_the_worst_frame(tmp_path, session):
    np.savez(tmp_path / "bed.npz", params=bed_motion(session.body), fps=np.float64(30))
    assert session.load_motion(tmp_path / "bed.npz")
    p = session.penetration
    assert p is session.penetration  # cached
    assert list(np.flatnonzero(p.objects.count)) == [8, 20] and p.objects.count[20] > p.objects.count[8] > 0
    assert not p.floor.count.any() and p.floor.worst == -1  # standing on the floor: clean
    assert p.worst == p.objects.worst == 20 and p.penetrating_frames == 2
    assert p.objects.depth[20] > p.objects.depth[8] > 0.01
    assert p.objects.describe().startswith(f"furniture: frame 21, {p.objects.count[20]} vertices")
    # seeking shows the worst frame, with exactly the vertices the profile counted
    session.seek(0)
    assert session.seek_worst_penetration() and session.frame_index == 20
    assert session.body_state.penetrating.sum() == p.objects.count[20]
    assert "worst penetration: furniture: frame 21" in session.status.text
    session.seek(0)
    assert session.seek_worst_penetration("objects") and session.frame_index == 20
    assert not session.seek_worst_penetration("floor") and session.frame_index == 20
    assert session.status.text == "no floor penetration in the motion"
    assert not session.seek_worst_penetration("ceiling") and session.status.is_error


def test_floor_and_furniture_have_their_own_worst_frames(tmp_path, session):
    """Frame 8 stands in the bed, frame 20 stands 0.30 m under the floor (on free floor):
    each channel finds its own worst frame, and the overall worst is the deeper one."""
    params = bed_motion(session.body, grazing=3, worst=8)
    params[20] = session.body.stand_params(0.3, 1.4, -0.30, -90.0)
    np.savez(tmp_path / "two.npz", params=params, fps=np.float64(30))
    assert session.load_motion(tmp_path / "two.npz")
    p = session.penetration
    assert p.objects.worst == 8 and p.floor.worst == 20
    assert p.floor.depth[20] == pytest.approx(0.30, abs=1e-3) and p.objects.count[20] == 0
    assert list(np.flatnonzero(p.floor.count)) == [20]
    assert session.seek_worst_penetration("floor") and session.frame_index == 20
    assert session.status.text.startswith("worst floor: frame 21,") and "30.0 cm" in session.status.text
    assert session.seek_worst_penetration("objects") and session.frame_index == 8
    assert session.seek_worst_penetration() and session.frame_index == p.worst
    assert p.worst == (20 if p.floor.depth[20] > p.objects.depth[8] else 8)


def test_big_scenes_get_a_playback_preview():
    from viewer.geometry import PLAYBACK_FACES, display_mesh, playback_preview

    big = display_mesh(cluttered_room(2))
    assert playback_preview(big, target=len(big.faces) + 1) is None
    small = playback_preview(big, target=len(big.faces) // 4)
    assert small is not None and len(small.faces) < 0.4 * len(big.faces)
    assert small.decimated_from == len(big.faces) and set(np.unique(small.face_labels)) <= set(np.unique(big.face_labels))
    assert PLAYBACK_FACES >= 50_000


def test_the_viewers_start_pose_is_the_clis():
    """One standing start: the viewer's body stands as `ssomotion synthesize` starts it
    (pose, arms included, and soles on the floor), at any heading."""
    from ssomotion.synthesis.targets import standing_params
    from viewer.body import ModelPoser, load_body_poser

    body = load_body_poser()
    assert isinstance(body, ModelPoser), body.describe()
    for x, y, floor_z, heading in ((0.5, -1.0, 0.0, 35.0), (-2.0, 0.3, 0.12, -150.0)):
        got = body.stand_params(x, y, floor_z, heading)
        np.testing.assert_array_equal(got, standing_params(body.model, (x, y), heading, floor_z))
        verts, joints = body.pose(got[None])
        assert verts[0, :, 2].min() == pytest.approx(floor_z, abs=1e-4)
        assert joints[0, 0, :2] == pytest.approx((x, y), abs=0.05)
