"""The typed model input: built from a collated dict or for a round, encoded and sampled
exactly as the dict it replaces; its known frames in-paint."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ssomotion.errors import ValueRangeError
from ssomotion.model.config import PRESETS, DiffusionConfig, ModelConfig, SamplerConfig, replace
from ssomotion.model.denoiser import SSOMotionModel
from ssomotion.model.diffusion import GaussianDiffusion
from ssomotion.model.guidance import GuidanceTargets
from ssomotion.model.inputs import ModelInput, round_input
from ssomotion.model.scene_encoder import scene_map_keys
from ssomotion.semantics.table import default_table
from ssomotion.train.synthetic import random_batch


@pytest.fixture(scope="module")
def model() -> SSOMotionModel:
    torch.manual_seed(0)
    table = torch.tensor(np.array(default_table().embeddings))
    cfg = ModelConfig(denoiser=replace(PRESETS["small"], latent=64, ff=128, layers=2), preset="tiny", control=True)
    m = SSOMotionModel(cfg, table).eval()
    with torch.no_grad():  # a control branch that does something (its zero linears start at zero)
        for p in m.control.zero_linears.parameters():
            p.normal_(0, 0.05, generator=torch.Generator().manual_seed(1))
    return m


def test_from_batch_reads_the_dict_and_the_model_takes_only_typed_inputs(model):
    """A collated batch dict is read once by ``ModelInput.from_batch``; the model takes the
    typed input (or its encoded conditions) and refuses a dict in one line."""
    batch = random_batch(2, seed=3)
    x, t = torch.randn(2, 30, 69, generator=torch.Generator().manual_seed(0)), torch.tensor([10, 700])
    inputs = ModelInput.from_batch(batch)
    assert inputs.has_scene and inputs.known is None and inputs.batch_size == 2
    with torch.no_grad():
        assert torch.equal(model(x, t, inputs), model(x, t, model.encode_conditions(inputs)))
        with pytest.raises(ValueRangeError, match=r"must be a ModelInput .*got dict"):
            model(x, t, batch)
        no_maps = {k: v for k, v in batch.items() if k != "down_rgb"}  # a missing map: no scene
        typed = ModelInput.from_batch(no_maps)
        assert typed.maps is None and not typed.has_scene
        out = model(x, t, typed)
        assert out.shape == (2, 30, 69) and torch.isfinite(out).all()


def test_round_input_rows_and_known_frames_inpaint(model):
    one = random_batch(1, seed=4)
    maps = {k: one[k].numpy() for k in scene_map_keys()}
    known = np.random.default_rng(0).normal(size=(1, 30, 69)).astype(np.float32)
    known_mask = np.zeros((1, 30), bool)
    known_mask[0, :5] = True
    inputs = round_input([1], one["joint_hint"].numpy(), one["joint_hint_mask"].numpy(), one["dir_hint"].numpy(), maps,
                         known, known_mask, semantics=False).rows(3)
    assert inputs.batch_size == 3 and inputs.known.shape == (3, 30, 69) and inputs.action.dtype == torch.int64
    assert all(not inputs.maps[k].any() for k in scene_map_keys() if k.endswith("_label"))
    assert torch.equal(inputs.maps["down_rgb"][2], torch.as_tensor(maps["down_rgb"][0]))
    diffusion = GaussianDiffusion(DiffusionConfig())
    sampler = SamplerConfig(steps=5)

    def gens():
        return [torch.Generator().manual_seed(s) for s in (1, 2, 3)]

    typed = diffusion.sample(model, inputs, sampler, generator=gens())
    with torch.no_grad():
        cond = model.encode_conditions(inputs)
    explicit = diffusion.sample(model, cond, sampler, known=inputs.known, known_mask=inputs.known_mask, generator=gens())
    assert torch.equal(typed, explicit)
    targets = GuidanceTargets.from_input(inputs)
    assert torch.equal(targets.hint, inputs.joint_hint) and not targets.xy_hint_mask.any()


def test_checks():
    batch = random_batch(2)
    with pytest.raises(ValueRangeError, match="15 scene map keys"):
        ModelInput(action=batch["action"], maps={"down_rgb": batch["down_rgb"]})
    with pytest.raises(ValueRangeError, match="go together"):
        ModelInput(action=batch["action"], known=torch.zeros(2, 30, 69))
    with pytest.raises(ValueRangeError, match="batch of one"):
        ModelInput.from_batch(batch).rows(4)
    moved = ModelInput.from_batch(batch).to("cpu")
    assert set(moved.maps) == set(scene_map_keys()) and moved.dir_hint.shape == (2, 66)
