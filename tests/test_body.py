"""Bodies: the mannequin in SMPL-X format, BodyModel, Motion, and the ``body`` command."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from ssomotion.body import skeleton as sk
from ssomotion.body.mannequin import MannequinSpec, write_mannequin
from ssomotion.body.model import ENV_SMPLX_DIR, BodyModel
from ssomotion.body.motion import MIRROR_WORLD, Motion
from ssomotion.body.motion_file import read_motion_file, write_motion_file
from ssomotion.body.poses import POSE_NAMES, named_pose, upright_orient
from ssomotion.body.rotations import matrix_to_6d, sixd_to_matrix, slerp_axis_angle
from ssomotion.errors import InputFileError, ValueRangeError

SMALL_SPEC = MannequinSpec(height=1.60, girth=1.15)


@pytest.fixture(scope="module")
def model(monkeypatch_module) -> BodyModel:
    monkeypatch_module.delenv(ENV_SMPLX_DIR, raising=False)
    return BodyModel()


@pytest.fixture(scope="module")
def monkeypatch_module():
    mp = pytest.MonkeyPatch()
    yield mp
    mp.undo()


@pytest.fixture(scope="module")
def user_folder(tmp_path_factory):
    """A 'licensed SMPL-X folder' as a user would have it: a second, differently
    proportioned mannequin written as SMPLX_NEUTRAL.npz."""
    folder = tmp_path_factory.mktemp("smplx_models")
    write_mannequin(folder / "SMPLX_NEUTRAL.npz", SMALL_SPEC)
    return folder


@pytest.fixture(scope="module")
def user_model(user_folder) -> BodyModel:
    return BodyModel(user_folder)


def pose_vector(**joints: tuple[str, float]) -> torch.Tensor:
    """(1, 69) rest-frame params with the given joints rotated: name=(axis, degrees)."""
    p = torch.zeros(1, 69)
    for name, (axis, degrees) in joints.items():
        j = sk.joint_index(name)
        p[0, 3 * j + "xyz".index(axis)] = np.radians(degrees)
    return p


def random_params(rng: np.random.Generator, n: int, pose_scale: float = 0.4) -> np.ndarray:
    p = np.zeros((n, 69), np.float32)
    p[:, :3] = rng.normal(0, 1.5, (n, 3))
    p[:, 3:66] = rng.normal(0, pose_scale, (n, 63))
    p[:, 66:] = rng.normal(0, 1.0, (n, 3))
    return p


def closed_mesh(model: BodyModel, params: torch.Tensor) -> trimesh.Trimesh:
    with torch.no_grad():
        v = model(params).vertices[0].numpy()
    return trimesh.Trimesh(v, model.faces, process=False)


# ---------------------------------------------------------------------- the mannequin file


def test_mannequin_is_a_smplx_file_loaded_by_smplx(model):
    import smplx

    data = np.load(model.path)
    v = data["v_template"].shape[0]
    assert v >= 9930
    assert data["f"].shape[1] == 3
    assert data["shapedirs"].shape == (v, 3, 20)
    assert data["posedirs"].shape == (v, 3, 486)
    assert data["J_regressor"].shape == (55, v)
    assert data["weights"].shape == (v, 55)
    assert data["kintree_table"].shape == (2, 55)
    np.testing.assert_array_equal(data["kintree_table"][0, 1:], sk.PARENTS[1:])
    assert data["hands_componentsl"].shape == data["hands_componentsr"].shape == (45, 45)
    assert data["lmk_faces_idx"].shape == (51,) and data["lmk_bary_coords"].shape == (51, 3)
    np.testing.assert_allclose(data["weights"].sum(1), 1.0, atol=1e-5)
    np.testing.assert_allclose(data["J_regressor"].sum(1), 1.0, atol=1e-5)
    assert data["weights"].min() >= 0 and data["J_regressor"].min() >= 0
    # The very smplx class a real file goes through.
    body = smplx.SMPLX(str(model.path), use_pca=False)
    out = body()
    assert out.vertices.shape == (1, v, 3)
    assert out.joints.shape == (1, 55 + 21 + 51, 3)
    assert isinstance(model.smplx, smplx.SMPLX)
    assert model.describe() == "built-in mannequin (not SMPL-X)"


def test_single_closed_surface(model):
    mesh = closed_mesh(model, torch.zeros(1, 69))
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume > 0.05  # m^3, an adult body (about 60 litres)
    assert len(mesh.split(only_watertight=False)) == 1


def test_rest_proportions(model):
    v = model.rest_vertices().numpy()
    assert model.rest_height() == pytest.approx(1.70, abs=0.03)
    pelvis = model.rest_pelvis().numpy()
    assert pelvis[1] - v[:, 1].min() == pytest.approx(0.93, abs=0.03)
    # SMPL-X orientation: y up, facing +z (nose in front), left side at +x.
    j = model.rest_joints().numpy()
    assert j[sk.joint_index("head"), 1] > j[0, 1]
    assert j[sk.joint_index("left_hip"), 0] > 0 > j[sk.joint_index("right_hip"), 0]
    assert j[sk.joint_index("left_wrist"), 0] > 0.5  # T-pose, arms out
    with torch.no_grad():
        extra = model(torch.zeros(1, 69), extra_joints=True).extra_joints[0].numpy()
    names = sk.EXTRA_JOINT_NAMES
    nose, lear, rear = (extra[names.index(n)] for n in ("nose", "left_ear", "right_ear"))
    assert nose[2] > j[sk.joint_index("head"), 2] + 0.08
    assert lear[0] > 0.06 and rear[0] < -0.06
    for side, sign in (("left", 1), ("right", -1)):
        toe, heel = extra[names.index(f"{side}_big_toe")], extra[names.index(f"{side}_heel")]
        assert toe[2] > 0.15 and heel[2] < -0.05 and sign * toe[0] > 0
        assert toe[1] - v[:, 1].min() < 0.04 and heel[1] - v[:, 1].min() < 0.02
        tip = extra[names.index(f"{side}_middle_tip")]
        assert sign * tip[0] > 0.8
    face = extra[21:]
    assert np.all(face[:, 2] > 0.05) and np.all(np.abs(face[:, 0]) < 0.07)


def test_shape_directions_do_what_they_say(model):
    base = model.rest_height()
    with torch.no_grad():
        taller = model.rest_vertices(torch.tensor([[2.0]]))[0]
        v0 = model(torch.zeros(1, 69)).vertices[0]
        wide = model(torch.zeros(1, 69), betas=torch.tensor([0.0, 2.0])).vertices[0]
    assert float(taller[:, 1].max() - taller[:, 1].min()) == pytest.approx(base * 1.08, rel=0.01)
    vol = lambda v: trimesh.Trimesh(v.numpy(), model.faces, process=False).volume  # noqa: E731
    assert vol(wide) > 1.15 * vol(v0)


@pytest.mark.parametrize(
    "pose",
    [
        dict(left_knee=("x", 90), right_knee=("x", 90)),
        dict(left_hip=("x", -90), right_hip=("x", -90)),
        dict(left_hip=("x", -90), right_hip=("x", -90), left_knee=("x", 90), right_knee=("x", 90)),
    ],
    ids=["knees90", "hips90", "sit"],
)
def test_bends_keep_the_body_closed_and_its_volume(model, pose):
    rest = closed_mesh(model, torch.zeros(1, 69))
    bent = closed_mesh(model, pose_vector(**pose))
    assert bent.is_watertight and bent.is_winding_consistent
    assert abs(bent.volume - rest.volume) < 0.10 * rest.volume
    # No collapse at the bent joints: they stay inside the skin.
    with torch.no_grad():
        joints = model(pose_vector(**pose)).joints[0].numpy()
    inside = bent.contains(joints[[1, 2, 4, 5]])
    assert inside.all()


# ---------------------------------------------------------------------- BodyModel


def test_forward_shapes_and_batching(model):
    rng = np.random.default_rng(0)
    params = torch.tensor(random_params(rng, 6)).reshape(2, 3, 69)
    out = model(params)
    v = model.num_vertices
    assert out.vertices.shape == (2, 3, v, 3)
    assert out.joints.shape == (2, 3, 55, 3)
    assert out.faces.shape[1] == 3 and out.faces.max() < v
    flat = model(params.reshape(6, 69))
    torch.testing.assert_close(flat.vertices.reshape(2, 3, v, 3), out.vertices)
    as_dict = model({"global_orient": params[..., :3], "body_pose": params[..., 3:66], "transl": params[..., 66:]})
    torch.testing.assert_close(as_dict.joints, out.joints)
    assert model.joints(params).shape == (2, 3, 22, 3)


@pytest.mark.slow
def test_fast_forward_equals_smplx_forward(model, user_model):
    rng = np.random.default_rng(1)
    params = torch.tensor(random_params(rng, 8))
    betas = torch.tensor(rng.normal(0, 1, (8, 10)), dtype=torch.float32)
    for m in (model, user_model):
        with torch.no_grad():
            fast = m(params, betas=betas, extra_joints=True)
            ref = m.smplx_forward(params, betas=betas)
        torch.testing.assert_close(fast.vertices, ref.vertices, atol=1e-5, rtol=0)
        torch.testing.assert_close(fast.joints, ref.joints, atol=1e-5, rtol=0)
        torch.testing.assert_close(fast.extra_joints, ref.extra_joints, atol=1e-5, rtol=0)


def test_fk_joints_equal_forward_joints(model):
    rng = np.random.default_rng(2)
    params = torch.tensor(random_params(rng, 16, pose_scale=0.8))
    betas = torch.tensor(rng.normal(0, 1, (16, 10)), dtype=torch.float32)
    with torch.no_grad():
        for b in (None, betas):
            full = model(params, betas=b).joints[:, :22]
            torch.testing.assert_close(model.joints(params, betas=b), full, atol=1e-5, rtol=0)


def test_gradients_reach_params_and_betas(model):
    params = torch.tensor(random_params(np.random.default_rng(3), 4), requires_grad=True)
    betas = torch.zeros(4, 10, requires_grad=True)
    target = torch.zeros(3)
    loss = (model(params, betas=betas).vertices - target).square().mean() + model.joints(params, betas=betas).square().mean()
    loss.backward()
    for g in (params.grad, betas.grad):
        assert g is not None and torch.isfinite(g).all() and g.abs().sum() > 0
    assert params.grad[:, 3:66].abs().sum() > 0 and params.grad[:, 66:].abs().sum() > 0


def test_no_hidden_rotation_world_is_z_up(model):
    params = torch.tensor(named_pose("stand", model))[None]
    out = model(params)
    v, j = out.vertices[0].detach().numpy(), out.joints[0].detach().numpy()
    assert v[:, 2].min() == pytest.approx(0.0, abs=1e-4)
    assert v[:, 2].max() == pytest.approx(1.70, abs=0.03)
    assert j[sk.joint_index("head"), 2] > j[0, 2]
    assert j[2, 0] - j[1, 0] > 0.1  # facing +y: the right hip is at +x
    # Identity orient = SMPL-X's own frame, y up (lying in the Z-up world).
    rest = model(torch.zeros(1, 69)).joints[0].detach()
    torch.testing.assert_close(rest, model.rest_joints())


def test_user_folder_goes_through_the_real_file_path(user_folder, user_model, monkeypatch):
    assert user_model.path == user_folder / "SMPLX_NEUTRAL.npz"
    assert str(user_folder) in user_model.describe() and "not SMPL-X" in user_model.describe()
    assert user_model.rest_height() == pytest.approx(1.60, abs=0.03)
    monkeypatch.setenv(ENV_SMPLX_DIR, str(user_folder))
    from_env = BodyModel()
    assert from_env.path == user_model.path and not from_env.is_builtin
    nested = user_folder.parent / "nested_models"
    (nested / "smplx").mkdir(parents=True)
    (nested / "smplx" / "SMPLX_NEUTRAL.npz").write_bytes(user_model.path.read_bytes())
    assert BodyModel(nested).path == nested / "smplx" / "SMPLX_NEUTRAL.npz"


def test_wrong_folder_lists_the_expected_files(tmp_path):
    with pytest.raises(InputFileError) as err:
        BodyModel(tmp_path, gender="female")
    message = str(err.value)
    assert "\n" not in message
    assert str(tmp_path / "SMPLX_FEMALE.npz") in message
    assert str(tmp_path / "smplx" / "SMPLX_FEMALE.npz") in message
    assert "SMPLX_NEUTRAL.npz" in message and "SMPLX_MALE.npz" in message
    with pytest.raises(ValueRangeError):
        BodyModel(tmp_path, gender="other")


def test_bad_model_file_names_what_is_missing(tmp_path):
    np.savez(tmp_path / "SMPLX_NEUTRAL.npz", v_template=np.zeros((10, 3)), f=np.zeros((1, 3), int))
    with pytest.raises(InputFileError, match="missing arrays .*shapedirs"):
        BodyModel(tmp_path)
    (tmp_path / "broken.npz").write_bytes(b"not a zip")
    with pytest.raises(InputFileError, match="not a readable"):
        BodyModel(tmp_path / "broken.npz")


# ---------------------------------------------------------------------- rotations


def test_6d_and_slerp():
    rng = np.random.default_rng(4)
    aa = torch.tensor(rng.normal(0, 1, (50, 3)))
    from ssomotion.body.rotations import axis_angle_to_matrix

    r = axis_angle_to_matrix(aa)
    torch.testing.assert_close(sixd_to_matrix(matrix_to_6d(r)), r)
    b = torch.tensor(rng.normal(0, 1, (50, 3)))
    torch.testing.assert_close(axis_angle_to_matrix(slerp_axis_angle(aa, b, torch.zeros(50))), r)
    torch.testing.assert_close(axis_angle_to_matrix(slerp_axis_angle(aa, b, torch.ones(50))), axis_angle_to_matrix(b))
    # Halfway: equal angles to both ends.
    mid = axis_angle_to_matrix(slerp_axis_angle(aa, b, torch.full((50,), 0.5)))
    angle = lambda x, y: torch.linalg.matrix_norm(x.transpose(-1, -2) @ y - torch.eye(3, dtype=x.dtype))  # noqa: E731
    torch.testing.assert_close(angle(r, mid), angle(mid, axis_angle_to_matrix(b)), atol=1e-6, rtol=1e-4)


# ---------------------------------------------------------------------- Motion

frames = st.integers(min_value=1, max_value=12)
seeds = st.integers(min_value=0, max_value=2**31 - 1)


def random_motion(seed: int, n: int) -> Motion:
    rng = np.random.default_rng(seed)
    return Motion(random_params(rng, n), fps=30, actions=("walk",) * n, source="test")


@settings(max_examples=25, deadline=None)
@given(seed=seeds, n=frames)
def test_canonicalize_is_a_rigid_move_to_the_body_frame(model, seed, n):
    m = random_motion(seed, n)
    r, t = m.canonical_transform(model)
    c = m.canonicalize(model)
    joints, canon = m.joints(model).astype(np.float64), c.joints(model)
    np.testing.assert_allclose(canon, joints @ r.T + t, atol=2e-5)
    np.testing.assert_allclose(canon[0, 0, :2], 0.0, atol=2e-5)
    np.testing.assert_allclose(canon[0, 0, 2], joints[0, 0, 2], atol=2e-5)  # height kept
    hips = canon[0, 2] - canon[0, 1]
    assert abs(hips[1]) < 1e-4 and hips[0] > 0
    np.testing.assert_allclose(c.canonicalize(model).params, c.params, atol=1e-4)


@settings(max_examples=25, deadline=None)
@given(seed=seeds, n=frames)
def test_mirror_is_an_involution_and_reflects_the_joints(model, seed, n):
    m = random_motion(seed, n)
    mirrored = m.mirror(model)
    np.testing.assert_allclose(mirrored.mirror(model).params, m.params, atol=1e-6)
    reflected = (m.joints(model) @ MIRROR_WORLD.T)[:, sk.BODY_MIRROR_INDEX]
    np.testing.assert_allclose(mirrored.joints(model), reflected, atol=1e-3)


@settings(max_examples=15, deadline=None)
@given(seed=seeds, n=st.integers(min_value=2, max_value=40), fps=st.sampled_from([10.0, 20.0, 24.0, 60.0, 120.0]))
def test_resample_keeps_endpoints(seed, n, fps):
    m = random_motion(seed, n)
    r = m.resample(fps)
    assert len(r) == round((n - 1) * fps / 30) + 1 and r.fps == fps
    np.testing.assert_array_equal(r.params[0], m.params[0])
    if len(r) > 1:
        np.testing.assert_array_equal(r.params[-1], m.params[-1])
    assert set(r.actions) == {"walk"}


def test_resample_interpolates_rotation_and_translation():
    a = np.zeros(69, np.float32)
    b = np.zeros(69, np.float32)
    b[3 * sk.joint_index("left_knee") + 0] = 1.0  # 1 rad about x
    b[66:] = [1.0, 2.0, 0.0]
    m = Motion(np.stack([a, b]), fps=1.0).resample(4.0)
    assert len(m) == 5
    np.testing.assert_allclose(m.params[2, 3 * sk.joint_index("left_knee")], 0.5, atol=1e-6)
    np.testing.assert_allclose(m.params[1, 66:], [0.25, 0.5, 0.0], atol=1e-6)


def test_motion_slice_concat_save_load(tmp_path, model):
    m = random_motion(5, 10).replace(betas=np.arange(3, dtype=np.float32) * 0.1)
    parts = [m.slice(0, 4), m.slice(4)]
    joined = Motion.concat(parts)
    np.testing.assert_array_equal(joined.params, m.params)
    assert joined.actions == m.actions and len(parts[0]) == 4
    path = write_motion_file(tmp_path / "clip.npz", m)
    back = read_motion_file(path).motion
    np.testing.assert_array_equal(back.params, m.params)
    np.testing.assert_array_equal(back.betas, m.betas)
    assert (back.fps, back.actions, back.source) == (m.fps, m.actions, m.source)
    assert back.joints(model).shape == (10, 22, 3)
    assert back.vertices(model).shape == (10, model.num_vertices, 3)
    np.testing.assert_allclose(Motion.from_6d(m.to_6d(), betas=m.betas).joints(model), m.joints(model), atol=1e-5)
    with pytest.raises(ValueRangeError):
        Motion.concat([m, m.resample(15)])
    with pytest.raises(ValueRangeError):
        Motion(np.zeros((3, 68)))
    with pytest.raises(ValueRangeError):
        Motion(np.zeros((2, 69)), actions=("walk", "dance"))
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(InputFileError, match="not a motion file"):
        read_motion_file(tmp_path / "other.npz")
    with pytest.raises(InputFileError):
        read_motion_file(tmp_path / "missing.npz")


def test_named_poses_stand_on_the_floor(model):
    for name in POSE_NAMES:
        p = named_pose(name, model)
        with torch.no_grad():
            out = model(torch.tensor(p)[None])
        assert out.vertices[0, :, 2].min().item() == pytest.approx(0.0, abs=1e-4)
    np.testing.assert_allclose(named_pose("rest")[:3], upright_orient(), atol=1e-6)


# ---------------------------------------------------------------------- the command


def test_cli_info_and_errors(capsys, tmp_path, monkeypatch):
    from ssomotion.cli import main

    monkeypatch.delenv(ENV_SMPLX_DIR, raising=False)
    assert main(["body", "info"]) == 0
    out = capsys.readouterr().out
    assert "built-in mannequin (not SMPL-X)" in out and "height:       1.70" in out
    assert main(["body", "info", "--smplx-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "SMPLX_NEUTRAL.npz" in err[0]


@pytest.mark.slow
def test_cli_render_writes_a_picture(tmp_path, monkeypatch):
    from PIL import Image

    from ssomotion.cli import main

    monkeypatch.delenv(ENV_SMPLX_DIR, raising=False)
    out = tmp_path / "body.png"
    assert main(["body", "render", "-o", str(out), "--pose", "sit,walk", "--size", "160x240"]) == 0
    image = np.asarray(Image.open(out).convert("RGB"))
    assert image.shape == (240, 320, 3)
    r, g, b = (image[..., k].astype(int) for k in range(3))
    skin = (r > g) & (g > b) & (r - b > 30)  # warm body pixels, not the white/grey background
    assert skin[:, :160].mean() > 0.02 and skin[:, 160:].mean() > 0.02
    assert main(["body", "render", "-o", str(out), "--pose", "dance"]) == 2
