"""Scene guidance: the terms, and guided sampling pushing a body out of a box."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import nn

from ssomotion.model.inputs import ModelInput
from ssomotion.body.model import default_body_model
from ssomotion.body.poses import named_pose, place_on_floor
from ssomotion.model.config import ACTIONS, GuidanceConfig, ModelConfig, SamplerConfig
from ssomotion.model.denoiser import Conditions, SSOMotionModel
from ssomotion.model.diffusion import GaussianDiffusion
from ssomotion.model.guidance import BodyPoints, GuidanceTargets, SceneGuidance
from ssomotion.model.sdf import SceneSDF
from ssomotion.occupancy import SceneOccupancy
from ssomotion.semantics.table import default_table
from ssomotion.semantics.vocab import GLOBAL
from ssomotion.train.synthetic import random_batch


SIT = ACTIONS.index("sit")
LIE = ACTIONS.index("lie")
WALK = ACTIONS.index("walk")


@pytest.fixture(scope="module")
def body():
    return default_body_model()


@pytest.fixture(scope="module")
def points(body) -> BodyPoints:
    return BodyPoints(body)


@pytest.fixture(scope="module")
def standing(body) -> torch.Tensor:
    """(1, 30, 69) a body standing still on the floor z = 0, pelvis above the origin."""
    return torch.tensor(place_on_floor(body, named_pose("stand")))[None, None].repeat(1, 30, 1)


@pytest.fixture(scope="module")
def box_sdf() -> SceneSDF:
    """A solid box x in [-0.12, 0.32], y in [-0.16, 0.16], z in [0, 0.52] around the legs."""
    lo, n = np.array([-0.6, -0.6, -0.2]), 30
    solid = np.zeros((n, n, n), bool)
    a = np.round((np.array([-0.12, -0.16, 0.0]) - lo) / 0.04).astype(int)
    b = np.round((np.array([0.32, 0.16, 0.52]) - lo) / 0.04).astype(int)
    solid[a[0] : b[0], a[1] : b[1], a[2] : b[2]] = True
    idx = np.argwhere(solid)
    occ = SceneOccupancy.from_voxels(idx, np.full((len(idx), 3), 90), np.full(len(idx), GLOBAL.id_of("table")), 0.04, lo, np.array([n] * 3))
    return SceneSDF.from_occupancy(occ)


class GaussianPrior(nn.Module):
    """The exact x0 predictor of data ~ N(m0, sd^2 I): a stand-in for a trained denoiser."""

    num_frames, motion_dim = 30, 69

    def __init__(self, m0: torch.Tensor, sd: float, diffusion: GaussianDiffusion):
        super().__init__()
        self.m0, self.sd = m0, sd
        self.abar = torch.as_tensor(diffusion.alphas_cumprod, dtype=torch.float32)

    @property
    def device(self) -> torch.device:
        return torch.device("cpu")

    def forward(self, x, t, cond, use_control=True):
        ab = self.abar[t].reshape(-1, 1, 1)
        gain = self.sd**2 * ab.sqrt() / (ab * self.sd**2 + 1 - ab)
        return self.m0 + gain * (x - ab.sqrt() * self.m0)


def _cond(b: int = 1) -> Conditions:
    return Conditions(action=torch.full((b,), SIT), joint_hint=torch.zeros(b, 30, 66), joint_frames=torch.zeros(b, 30, dtype=torch.bool))


def test_terms_of_a_still_body_on_the_floor(points, standing, box_sdf):
    cfg = GuidanceConfig()
    targets = GuidanceTargets(action=torch.tensor([SIT]), floor_z=torch.zeros(1))
    walk = GuidanceTargets(action=torch.tensor([ACTIONS.index("walk")]), floor_z=torch.zeros(1))
    sit_terms = SceneGuidance(cfg, points, targets).losses(standing)
    walk_terms = SceneGuidance(cfg, points, walk).losses(standing)
    assert sit_terms["smoothness"].item() == 0 and sit_terms["skating"].item() == 0
    assert "penetration" not in sit_terms  # no SDF given
    on_floor = walk_terms["foot_contact"].item()
    assert on_floor < 0.1 * 0.01  # the toes and heels are within 2 cm of the floor
    lifted = standing.clone()
    lifted[..., 68] += 0.2
    assert SceneGuidance(cfg, points, walk).losses(lifted)["foot_contact"].item() == pytest.approx(on_floor + 0.1 * 0.2, rel=1e-4)
    inside = SceneGuidance(cfg, points, GuidanceTargets(action=torch.tensor([SIT]), sdf=box_sdf)).losses(standing)
    assert inside["penetration"].item() > 1.0  # weight 1e3 x mean depth inside the box


def test_hint_term_and_scale(points, standing):
    joints = points.joints(standing.reshape(-1, 69)).reshape(1, 30, 22, 3)
    mask = torch.zeros(1, 30, 22, dtype=torch.bool)
    mask[0, [0, 10, 20], 0] = True
    targets = GuidanceTargets(action=torch.tensor([SIT]), hint=joints + torch.tensor([0.0, 0.3, 0.0]), hint_mask=mask)
    g = SceneGuidance(GuidanceConfig(), points, targets)
    assert g.losses(standing)["hint"].item() == pytest.approx(0.3 * 3, rel=1e-4)  # per-frame norms, summed
    assert g.scale("cpu").item() == pytest.approx(20 / 3)


@pytest.mark.parametrize("via", ["x0", "model", "x"])
def test_guided_sampling_reduces_penetration(points, standing, box_sdf, via):
    diffusion = GaussianDiffusion()
    prior = GaussianPrior(standing, 0.05, diffusion)
    targets = GuidanceTargets(action=torch.tensor([SIT]), sdf=box_sdf)
    guidance = SceneGuidance(GuidanceConfig(via=via), points, targets)
    before = guidance.losses(standing)["penetration"].item()
    run = lambda g: diffusion.sample(prior, _cond(), SamplerConfig(steps=20), guidance=g, generator=torch.Generator().manual_seed(1))  # noqa: E731
    plain, guided = run(None), run(guidance)
    pene_plain = guidance.losses(plain)["penetration"].item()
    pene_guided = guidance.losses(guided)["penetration"].item()
    assert pene_plain > 0.5 * before
    assert pene_guided < 0.1 * pene_plain and torch.isfinite(guided).all()


def test_surface_points_equal_the_full_mesh(body, points):
    from ssomotion.body.model import BodyModel
    from ssomotion.model.guidance import posed_vertices

    params = 0.3 * torch.randn(4, 69, generator=torch.Generator().manual_seed(0))
    ids = torch.cat([points.surface_ids, points.foot_ids])
    torch.testing.assert_close(posed_vertices(body, params, ids), body(params).vertices[:, ids])
    own = BodyModel()  # with pose blend shapes (the mannequin has none; SMPL-X has)
    own.smplx.posedirs = 1e-3 * torch.randn(own.smplx.posedirs.shape, generator=torch.Generator().manual_seed(1))
    own.has_posedirs = True
    torch.testing.assert_close(posed_vertices(own, params, ids), own(params).vertices[:, ids], rtol=1e-5, atol=1e-6)


def test_guidance_with_zero_weights_changes_nothing(points, standing, box_sdf):
    from ssomotion.model.config import TermWeights

    diffusion = GaussianDiffusion()
    prior = GaussianPrior(standing, 0.05, diffusion)
    off = SceneGuidance(GuidanceConfig(weights=(TermWeights(),) * 4), points, GuidanceTargets(action=torch.tensor([SIT]), sdf=box_sdf))
    run = lambda g: diffusion.sample(prior, _cond(), SamplerConfig(steps=10), guidance=g, generator=torch.Generator().manual_seed(2))  # noqa: E731
    assert torch.equal(run(None), run(off))


def test_guidance_steps_only_for_t_at_least_10(points, standing, box_sdf):
    diffusion = GaussianDiffusion()
    prior = GaussianPrior(standing, 0.05, diffusion)
    guidance = SceneGuidance(GuidanceConfig(via="x"), points, GuidanceTargets(action=torch.tensor([SIT]), sdf=box_sdf))
    steps = list(diffusion.denoise(prior, _cond(), SamplerConfig(steps=20), guidance=guidance, generator=torch.Generator().manual_seed(0)))
    assert [s.guidance_loss is not None for s in steps] == [s.t >= 10 for s in steps]


@pytest.mark.parametrize("preset", ["small", "paper"])
def test_guidance_runs_with_both_presets(body, points, box_sdf, preset):
    model = SSOMotionModel(ModelConfig.from_preset(preset, control=True), torch.tensor(np.array(default_table().embeddings))).eval()
    batch = random_batch(1)
    batch["action"] = torch.tensor([SIT])
    cond = model.encode_conditions(ModelInput.from_batch(batch))
    guidance = SceneGuidance(GuidanceConfig(), points, GuidanceTargets(action=cond.action, sdf=box_sdf, floor_z=torch.zeros(1)))
    diffusion = GaussianDiffusion()
    steps = list(diffusion.denoise(model, cond, SamplerConfig(steps=3), guidance=guidance, generator=torch.Generator().manual_seed(0)))
    assert len(steps) == 3 and steps[0].guidance_loss is not None and torch.isfinite(steps[-1].x_prev).all()
    assert all(p.grad is None for p in model.parameters())  # guidance differentiates x only


def test_point_skinner_gives_the_models_joints_and_vertices(body, points):
    """One 22-joint pass (tail joints folded into their body ancestors) equals the full
    55-joint forward: joints and the picked vertices, with and without pose blend shapes."""
    from ssomotion.body.model import BodyModel, PointSkinner

    params = 0.4 * torch.randn(5, 69, generator=torch.Generator().manual_seed(3))
    ids = torch.cat([points.surface_ids, points.foot_ids, torch.arange(0, body.num_vertices, 997)])
    joints, verts = PointSkinner(body, ids)(params)
    full = body(params)
    torch.testing.assert_close(joints, full.joints[:, :22], rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(verts, full.vertices[:, ids], rtol=1e-5, atol=1e-6)
    own = BodyModel()
    own.smplx.posedirs = 1e-3 * torch.randn(own.smplx.posedirs.shape, generator=torch.Generator().manual_seed(1))
    own.has_posedirs = True
    _, verts = PointSkinner(own, ids)(params)
    torch.testing.assert_close(verts, own(params).vertices[:, ids], rtol=1e-5, atol=1e-6)


def test_body_state_joints_equal_forward_kinematics(points, standing):
    from ssomotion.model.guidance import BodyState

    moved = standing + 0.2 * torch.randn(standing.shape, generator=torch.Generator().manual_seed(4))
    state = BodyState(moved, points)
    torch.testing.assert_close(state.joints, points.joints(moved.reshape(-1, 69)).reshape(state.joints.shape), rtol=1e-5, atol=1e-6)


def test_refinement_pulls_the_clip_to_its_hint_smoothly_and_keeps_the_history(points, standing):
    """The final refinement moves the last frame toward its hint by bending the free frames
    along a ramp (no jump at the end), and leaves the history frames alone."""
    joints = points.joints(standing.reshape(-1, 69)).reshape(1, 30, 22, 3)
    hint = joints.clone()
    hint[0, -1, 0, 0] += 0.3  # pelvis 30 cm further along x at the last frame
    mask = torch.zeros(1, 30, 22, dtype=torch.bool)
    mask[0, -1, 0] = True
    g = SceneGuidance(GuidanceConfig(), points, GuidanceTargets(action=torch.tensor([WALK]), hint=hint, hint_mask=mask))
    out = g.refine(standing.clone(), free_from=5, iterations=20)
    dx = (out - standing)[0, :, 66]  # translation x per frame
    assert (out[0, :5] - standing[0, :5]).abs().max().item() < 1e-6
    assert abs(dx[-1].item() - 0.3) < 0.07  # reaches the hint to within about one step
    assert (dx[5:].diff() >= -1e-6).all()  # grows monotonically: a ramp, not a jump
    assert dx[17].item() < 0.6 * dx[-1].item()
    assert g.losses(out)["hint"].item() < g.losses(standing)["hint"].item()


def test_guidance_steps_are_clipped(points, standing):
    joints = points.joints(standing.reshape(-1, 69)).reshape(1, 30, 22, 3)
    mask = torch.zeros(1, 30, 22, dtype=torch.bool)
    mask[0, -1] = True
    targets = GuidanceTargets(action=torch.tensor([LIE]), hint=joints + 5.0, hint_mask=mask)  # lie: hint weight 1e2
    g = SceneGuidance(GuidanceConfig(max_step=0.05), points, targets)
    new, _ = g.apply(standing, torch.ones(1, 1, 1), None, None, None, x0=standing)
    assert (new - standing).abs().max().item() <= 0.05 + 1e-6


def test_per_step_guidance_only_for_the_step_actions(points, standing):
    """Walks get no per-step guidance by default (their samples are not moved, and a batch of
    walks skips the computation); the other rows of a mixed batch still are."""
    from ssomotion.errors import ValueRangeError

    joints = points.joints(standing.reshape(-1, 69)).reshape(1, 30, 22, 3).repeat(2, 1, 1, 1)
    mask = torch.zeros(2, 30, 22, dtype=torch.bool)
    mask[:, -1] = True
    x = standing.repeat(2, 1, 1)
    walk, sit = ACTIONS.index("walk"), SIT
    mixed = SceneGuidance(GuidanceConfig(), points, GuidanceTargets(action=torch.tensor([walk, sit]), hint=joints + 0.3, hint_mask=mask))
    new, loss = mixed.apply(x, torch.ones(1, 1, 1), None, None, None, x0=x)
    assert torch.equal(new[0], x[0]) and not torch.equal(new[1], x[1]) and loss.shape == (2,)
    walks = SceneGuidance(GuidanceConfig(), points, GuidanceTargets(action=torch.tensor([walk, walk]), hint=joints + 0.3, hint_mask=mask))
    new, loss = walks.apply(x, torch.ones(1, 1, 1), None, None, None, x0=x)
    assert new is x and loss is None
    official = SceneGuidance(GuidanceConfig(step_actions=ACTIONS), points, walks.targets)
    new, loss = official.apply(x, torch.ones(1, 1, 1), None, None, None, x0=x)
    assert not torch.equal(new, x) and loss is not None
    with pytest.raises(ValueRangeError, match="step_actions"):
        GuidanceConfig(step_actions=("run",))


def test_farthest_points_are_greedy_spread_and_a_longer_run_extends_a_shorter_one():
    """The resumed runs give what one greedy run from scratch gives (written out here), for
    any order of requests, and the points are spread: each pick is the farthest from those
    before it."""
    from ssomotion.model.guidance import farthest_points

    rng = np.random.default_rng(3)
    pts = rng.normal(size=(500, 3))

    def greedy(k):
        chosen = [0]
        for _ in range(1, k):
            d = np.min(np.linalg.norm(pts[:, None] - pts[chosen][None], axis=-1), axis=1)
            chosen.append(int(np.argmax(d)))
        return np.array(chosen)

    want = greedy(60)
    for k in (10, 60, 25, 1, 60):
        np.testing.assert_array_equal(farthest_points(pts, k), want[:k])
    assert len(set(farthest_points(pts, 60).tolist())) == 60
    few = farthest_points(pts[:40], 80)  # more asked than there are: every point once
    assert sorted(few.tolist()) == list(range(40))
