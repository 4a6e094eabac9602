"""Diffusion: the cosine schedule, q_sample / posterior, respacing, the sampling iterator, losses."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from ssomotion.model.inputs import ModelInput
from ssomotion.errors import ValueRangeError
from ssomotion.model.config import PRESETS, DiffusionConfig, ModelConfig, SamplerConfig, replace
from ssomotion.model.denoiser import SSOMotionModel
from ssomotion.model.diffusion import GaussianDiffusion, cosine_betas, masked_mse, space_timesteps
from ssomotion.train.synthetic import random_batch



@pytest.fixture(scope="module")
def diffusion() -> GaussianDiffusion:
    return GaussianDiffusion(DiffusionConfig())


@pytest.fixture(scope="module")
def tiny_model() -> SSOMotionModel:
    torch.manual_seed(0)
    cfg = ModelConfig(denoiser=replace(PRESETS["small"], latent=64, ff=128, layers=2), preset="tiny")
    return SSOMotionModel(cfg).eval()


def test_cosine_schedule_values(diffusion):
    abar = diffusion.alphas_cumprod
    f = lambda t: math.cos((t / 1000 + 0.008) / 1.008 * math.pi / 2) ** 2  # noqa: E731
    assert len(abar) == 1000
    for t in (0, 1, 99, 499, 900):
        assert abar[t] == pytest.approx(f(t + 1) / f(0), rel=1e-9)
    assert abar[0] == pytest.approx(0.99996, abs=2e-5)
    assert abar[499] == pytest.approx(0.49384, abs=1e-5)  # about half way
    assert abar[-1] < 1e-6 and np.all(np.diff(abar) < 0)
    betas = cosine_betas(1000)
    assert betas.max() == pytest.approx(0.999) and betas.min() > 0


def test_q_sample_statistics(diffusion):
    x0 = torch.full((20000, 1), 2.0, dtype=torch.float64)
    t = torch.full((20000,), 300)
    xt = diffusion.q_sample(x0, t, torch.randn(20000, 1, generator=torch.Generator().manual_seed(0), dtype=torch.float64))
    abar = diffusion.alphas_cumprod[300]
    assert xt.mean().item() == pytest.approx(2 * math.sqrt(abar), abs=0.02)
    assert xt.std().item() == pytest.approx(math.sqrt(1 - abar), abs=0.02)
    torch.testing.assert_close(diffusion.q_sample(x0[:3], torch.zeros(3, dtype=torch.long), torch.zeros(3, 1, dtype=torch.float64)), x0[:3] * math.sqrt(diffusion.alphas_cumprod[0]))


def test_posterior_closed_form(diffusion):
    g = torch.Generator().manual_seed(1)
    x0, xt = torch.randn(4, 30, 69, generator=g, dtype=torch.float64), torch.randn(4, 30, 69, generator=g, dtype=torch.float64)
    t = torch.tensor([1, 10, 500, 999])
    mean, var, logvar = diffusion.q_posterior(x0, xt, t)
    for i, ti in enumerate(t.tolist()):
        ab, ab_prev = diffusion.alphas_cumprod[ti], diffusion.alphas_cumprod[ti - 1]
        beta = 1 - ab / ab_prev
        expect = math.sqrt(ab_prev) * beta / (1 - ab) * x0[i] + math.sqrt(1 - beta) * (1 - ab_prev) / (1 - ab) * xt[i]
        torch.testing.assert_close(mean[i], expect)
        assert var[i].flatten()[0].item() == pytest.approx((1 - ab_prev) / (1 - ab) * beta, rel=1e-9)
    # at t = 0 the posterior mean is x0 itself
    m0, _, _ = diffusion.q_posterior(x0[:1], xt[:1], torch.tensor([0]))
    torch.testing.assert_close(m0, x0[:1])
    # x_t built from x0 and its own noise: the posterior of the true x0 reduces the error to x0
    xt_true = diffusion.q_sample(x0, t, xt)
    m, _, _ = diffusion.q_posterior(x0, xt_true, t)
    assert ((m - x0).pow(2).mean((1, 2)) <= (xt_true - x0).pow(2).mean((1, 2)) + 1e-12).all()


def test_respacing(diffusion):
    assert space_timesteps(1000, 50)[[0, -1]].tolist() == [0, 999]
    for k in (1000, 100, 50, 20):
        chain = diffusion.respaced(k)
        assert len(chain) == k and chain.timesteps.unique().numel() == k
        torch.testing.assert_close(chain.alphas_cumprod, torch.as_tensor(diffusion.alphas_cumprod[chain.timesteps.numpy()]))
    full = diffusion.respaced(1000)
    torch.testing.assert_close(full.betas, torch.as_tensor(diffusion.betas), rtol=1e-9, atol=1e-12)
    torch.testing.assert_close(full.posterior_variance, diffusion.chain.posterior_variance)


@pytest.mark.parametrize("method,steps", [("ddpm", 50), ("ddim", 20), ("ddpm", 100)])
def test_iterator_yields_requested_steps_and_inpaints(diffusion, tiny_model, method, steps):
    batch = random_batch(2)
    known = torch.randn(2, 30, 69, generator=torch.Generator().manual_seed(5))
    mask = torch.zeros(2, 30, dtype=torch.bool)
    mask[:, :5] = True  # history
    mask[1, -1] = True  # a target frame
    cond = tiny_model.encode_conditions(ModelInput.from_batch(batch))
    seen = list(diffusion.denoise(tiny_model, cond, SamplerConfig(steps=steps, method=method), known=known, known_mask=mask,
                                  generator=torch.Generator().manual_seed(0)))
    assert len(seen) == steps
    ts = [s.t for s in seen]
    assert ts[0] == 999 and ts[-1] == 0 and all(a > b for a, b in zip(ts, ts[1:]))
    assert [s.index for s in seen] == list(range(steps))
    for a, b in zip(seen, seen[1:]):
        assert torch.equal(a.x_prev, b.x_t)
    for s in seen:
        assert s.x0.shape == (2, 30, 69) and torch.isfinite(s.x_t).all()
        if s.t >= 50:
            assert torch.equal(s.x0[mask], known[mask])
        else:
            assert not torch.equal(s.x0[mask], known[mask])
    # the last step lands on the prediction (no noise at t = 0)
    if method == "ddpm":
        torch.testing.assert_close(seen[-1].x_prev, seen[-1].x0)


def test_sampling_is_seeded(diffusion, tiny_model):
    cond = tiny_model.encode_conditions(ModelInput.from_batch(random_batch(1)))
    a = diffusion.sample(tiny_model, cond, SamplerConfig(steps=10), generator=torch.Generator().manual_seed(3))
    b = diffusion.sample(tiny_model, cond, SamplerConfig(steps=10), generator=torch.Generator().manual_seed(3))
    c = diffusion.sample(tiny_model, cond, SamplerConfig(steps=10), generator=torch.Generator().manual_seed(4))
    assert torch.equal(a, b) and not torch.equal(a, c)


def test_one_generator_per_row_makes_rows_independent_of_the_batch(diffusion, tiny_model):
    """With a generator per batch row, row i's noise comes from generator i alone: each row
    of a batch is the row sampled alone with the same generator seed; a single generator
    keeps drawing the whole batch at once."""
    batch = random_batch(3)
    known = torch.randn(3, 30, 69, generator=torch.Generator().manual_seed(5))
    mask = torch.zeros(3, 30, dtype=torch.bool)
    mask[:, :5] = True
    seeds = [7, 11, 7000]
    sampler = SamplerConfig(steps=10)

    def run(rows, gen):
        sub = {k: v[rows] for k, v in batch.items()}
        return diffusion.sample(tiny_model, tiny_model.encode_conditions(ModelInput.from_batch(sub)), sampler, known=known[rows],
                                known_mask=mask[rows], generator=gen)

    together = run([0, 1, 2], [torch.Generator().manual_seed(s) for s in seeds])
    for i, s in enumerate(seeds):
        alone = run([i], [torch.Generator().manual_seed(s)])
        torch.testing.assert_close(together[i : i + 1], alone, atol=1e-4, rtol=0)
    # a list of one generator is the single generator, bit for bit
    assert torch.equal(run([1], [torch.Generator().manual_seed(11)]), run([1], torch.Generator().manual_seed(11)))
    # rows 0 and 2 of a two-row batch: the same as in the three-row batch
    pair = run([0, 2], [torch.Generator().manual_seed(s) for s in (seeds[0], seeds[2])])
    torch.testing.assert_close(pair, together[[0, 2]], atol=1e-4, rtol=0)
    with pytest.raises(ValueRangeError, match="expected 3 generators"):
        run([0, 1, 2], [torch.Generator().manual_seed(s) for s in seeds[:2]])
    with pytest.raises(ValueRangeError, match="torch.Generator"):
        run([0, 1], [torch.Generator(), 3])


def test_training_losses_terms_and_masks(diffusion, tiny_model):
    from ssomotion.body.model import default_body_model

    body = default_body_model()
    batch = random_batch(3)
    x0 = batch["motion"]
    cond = tiny_model.encode_conditions(ModelInput.from_batch(batch))
    t = torch.tensor([5, 500, 990])
    noise = torch.randn_like(x0)
    terms = diffusion.training_losses(tiny_model, x0, cond, t, body.joints, noise=noise)
    assert set(terms) == {"mse", "transl_mse", "vel_mse", "foot_mse", "loss"}
    assert (terms["foot_mse"] == 0).all()  # off by default, as the paper
    assert all(v.shape == (3,) and torch.isfinite(v).all() for v in terms.values())
    torch.testing.assert_close(terms["loss"], terms["mse"] + terms["transl_mse"] + terms["vel_mse"])
    with torch.no_grad():
        pred = tiny_model(diffusion.q_sample(x0, t, noise), t, cond)
    torch.testing.assert_close(terms["mse"], (pred - x0).pow(2).mean((1, 2)))
    # frames outside the mask do not count
    mask = torch.ones(3, 30, dtype=torch.bool)
    mask[:, 20:] = False
    masked = diffusion.training_losses(tiny_model, x0, cond, t, body.joints, frame_mask=mask, noise=noise)
    torch.testing.assert_close(masked["mse"], (pred - x0)[:, :20].pow(2).mean((1, 2)))
    # the velocity term goes through the body model (differentiable)
    terms["vel_mse"].sum().backward()
    assert tiny_model.base.output.weight.grad is not None


def test_foot_contact_loss_counts_only_planted_feet(tiny_model):
    """MDM's foot-contact term: the predicted foot-joint velocity, on the frames where the
    data's foot joint is still. A data clip standing still plants every foot on every frame;
    a clip sliding at 1 m/s plants none (so the term is 0 whatever the prediction)."""
    from ssomotion.body.model import default_body_model
    from ssomotion.model.config import FOOT_JOINTS

    body = default_body_model()
    diff = GaussianDiffusion(DiffusionConfig(steps=100, lambda_foot=10.0))
    batch = random_batch(2)
    x0 = batch["motion"].clone()
    x0[:] = x0[:, :1]  # both clips stand still in their first pose
    x0[1, :, 66] = torch.arange(30) / 30.0  # the second slides along x at 1 m/s
    cond = tiny_model.encode_conditions(ModelInput.from_batch(batch))
    t = torch.tensor([50, 50])
    noise = torch.randn_like(x0)
    terms = diff.training_losses(tiny_model, x0, cond, t, body.joints, noise=noise)
    with torch.no_grad():
        pred = tiny_model(diff.q_sample(x0, t, noise), t, cond)
        j = body.joints(pred.reshape(-1, 69)).reshape(2, 30, -1, 3)[:, :, list(FOOT_JOINTS)]
    expected = (j[0, 1:] - j[0, :-1]).pow(2).sum(-1).sum(-1).mean()
    torch.testing.assert_close(terms["foot_mse"][0], expected)
    assert terms["foot_mse"][1] == 0
    torch.testing.assert_close(terms["loss"], terms["mse"] + terms["transl_mse"] + terms["vel_mse"] + 10.0 * terms["foot_mse"])
    with pytest.raises(ValueRangeError, match="loss weights"):
        DiffusionConfig(lambda_foot=-1.0)


def test_masked_mse():
    a, b = torch.zeros(2, 4, 3), torch.ones(2, 4, 3)
    b[0, 2:] = 3
    mask = torch.tensor([[1, 1, 0, 0], [1, 1, 1, 1]], dtype=torch.bool)
    torch.testing.assert_close(masked_mse(a, b, mask), torch.tensor([1.0, 1.0]))
