"""Denoiser: shapes of both presets, the control branch is a no-op at init, masks."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ssomotion.model.inputs import ModelInput
from ssomotion.model.config import PRESETS, ModelConfig, replace
from ssomotion.model.denoiser import SSOMotionModel, joint_hint_inputs
from ssomotion.model.scene_encoder import scene_map_keys
from ssomotion.semantics.table import default_table
from ssomotion.train.synthetic import random_batch



@pytest.fixture(scope="module")
def table() -> torch.Tensor:
    return torch.tensor(np.array(default_table().embeddings))


def tiny_config(**kw) -> ModelConfig:
    return ModelConfig(denoiser=replace(PRESETS["small"], latent=64, ff=128, layers=2), preset="tiny", **kw)


def _randomise(module: torch.nn.Module, seed: int = 0) -> None:
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in module.parameters():
            p.copy_(0.05 * torch.randn(p.shape, generator=g))


def _inputs(b: int, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    return torch.randn(b, 30, 69, generator=g), torch.randint(0, 1000, (b,), generator=g)


@pytest.mark.parametrize("preset,batch", [("small", 4), ("paper", 2)])
def test_shapes_of_both_presets(table, preset, batch):
    cfg = ModelConfig.from_preset(preset, control=True)
    model = SSOMotionModel(cfg, table).eval()
    x, t = _inputs(batch)
    data = random_batch(batch)
    with torch.no_grad():
        cond = model.encode_conditions(ModelInput.from_batch(data))
        out = model(x, t, cond)
    assert out.shape == (batch, 30, 69)
    assert cond.correlation.scene.shape == (batch, 8, cfg.denoiser.latent // 8)
    assert len(model.control.zero_linears) == cfg.denoiser.layers == len(model.base.stack.layers)
    assert model.base.stack.layers[0].linear1.out_features == cfg.denoiser.ff


def test_control_branch_is_a_no_op_at_init(table):
    model = SSOMotionModel(ModelConfig.from_preset("small", control=True), table).eval()
    x, t = _inputs(3)
    batch = random_batch(3)
    with torch.no_grad():
        cond = model.encode_conditions(ModelInput.from_batch(batch))
        with_control = model(x, t, cond)
        without = model(x, t, cond, use_control=False)
        control = model.control(x, t, cond)
    assert all(torch.count_nonzero(c) == 0 for c in control)
    torch.testing.assert_close(with_control, without, rtol=0, atol=1e-6)
    # and the same as a base-only model holding the same base weights
    base_only = SSOMotionModel(ModelConfig.from_preset("small")).eval()
    base_only.base.load_state_dict(model.base.state_dict())
    with torch.no_grad():
        torch.testing.assert_close(base_only(x, t, base_only.encode_conditions(ModelInput.from_batch(batch))), without, rtol=0, atol=1e-6)


def test_scene_valid_zero_masks_the_scene(table):
    model = SSOMotionModel(tiny_config(control=True), table).eval()
    _randomise(model.control)  # make every hint path live (no zero init)
    x, t = _inputs(2)
    a = random_batch(2, seed=1, scene_valid=0.0)
    other = random_batch(2, seed=2)
    b = {**a, **{k: other[k] for k in scene_map_keys()}}  # different maps, same everything else
    with torch.no_grad():
        out_a, out_b = model(x, t, model.encode_conditions(ModelInput.from_batch(a))), model(x, t, model.encode_conditions(ModelInput.from_batch(b)))
        torch.testing.assert_close(out_a, out_b, rtol=0, atol=0)
        ca, cb = (model.encode_conditions(ModelInput.from_batch({**d, "scene_valid": torch.ones(2)})) for d in (a, b))
        valid_a, valid_b = model(x, t, ca), model(x, t, cb)
    assert (ca.correlation.scene - cb.correlation.scene).abs().max() > 1e-3
    assert (valid_a - valid_b).abs().max() > 0  # with a scene, the maps matter


def test_partial_scene_batch_matches_per_sample(table):
    model = SSOMotionModel(tiny_config(control=True), table).eval()
    _randomise(model.control, 3)
    x, t = _inputs(3)
    batch = random_batch(3, seed=4)
    batch["scene_valid"] = torch.tensor([1.0, 0.0, 1.0])
    with torch.no_grad():
        joint = model(x, t, model.encode_conditions(ModelInput.from_batch(batch)))
        for i in range(3):
            one = {k: v[i : i + 1] for k, v in batch.items()}
            torch.testing.assert_close(joint[i : i + 1], model(x[i : i + 1], t[i : i + 1], model.encode_conditions(ModelInput.from_batch(one))), rtol=1e-4, atol=1e-5)


def test_joint_hint_only_on_hinted_frames(table):
    batch = random_batch(2)
    hint, frames = joint_hint_inputs(ModelInput.from_batch(batch), 2, 30, "cpu")
    assert hint.shape == (2, 30, 66) and frames.shape == (2, 30)
    mask = batch["joint_hint_mask"]
    torch.testing.assert_close(frames, mask.any(-1))
    assert torch.all(hint.reshape(2, 30, 22, 3)[~mask] == 0)
    model = SSOMotionModel(tiny_config()).eval()
    _randomise(model.base.joint_hint)
    cond = model.encode_conditions(ModelInput.from_batch(batch))
    emb = model.base.joint_hint(cond.joint_hint, cond.joint_frames)
    assert torch.all(emb[~cond.joint_frames] == 0) and torch.count_nonzero(emb[cond.joint_frames]) > 0


def test_action_and_timestep_change_the_step_token():
    model = SSOMotionModel(tiny_config()).eval()
    stack = model.base.stack
    t = torch.tensor([10, 10, 500])
    a = torch.tensor([0, 1, 0])
    tok = stack.step_token(t, a)
    assert tok.shape == (3, 64)
    assert not torch.allclose(tok[0], tok[1]) and not torch.allclose(tok[0], tok[2])
    torch.testing.assert_close(tok[1] - tok[0], stack.action[1] - stack.action[0])


def test_control_copy_init(table):
    model = SSOMotionModel(tiny_config(control=True), table)
    model.init_control_from_base()
    for (ka, va), (kb, vb) in zip(model.base.stack.state_dict().items(), model.control.stack.state_dict().items()):
        assert ka == kb and torch.equal(va, vb)
    assert all(torch.count_nonzero(p) == 0 for p in model.control.zero_linears.parameters())
