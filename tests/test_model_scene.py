"""Scene encoder: shapes, zero init, the once-per-class reduction, the input transforms, the cost table."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ssomotion.model.config import SceneEncoderConfig
from ssomotion.model.cost import PAPER_GFLOPS, cost_table, scene_comprehension_cost
from ssomotion.model.scene_encoder import SceneEncoder, SharedEncoder, plane_widths, scene_map_keys
from ssomotion.occupancy.triplane import MODEL_PLANES
from ssomotion.semantics.table import default_table
from ssomotion.train.synthetic import random_batch



@pytest.fixture(scope="module")
def table() -> torch.Tensor:
    return torch.tensor(np.array(default_table().embeddings))


def _randomise(module: torch.nn.Module, seed: int = 0) -> None:
    """Overwrite every parameter (the zero-initialised ones too) with small random values."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in module.parameters():
            p.copy_(0.05 * torch.randn(p.shape, generator=g))


def _maps(batch: dict) -> dict:
    return {k: batch[k] for k in scene_map_keys()}


@pytest.mark.parametrize("latent", [512, 256])
def test_scene_tokens_shape_and_zero_init(table, latent):
    enc = SceneEncoder(SceneEncoderConfig(), latent, table)
    tokens = enc(_maps(random_batch(2)))
    assert tokens.shape == (2, 8, latent // 8)
    assert torch.count_nonzero(tokens) == 0  # per-plane linears start at zero


def test_token_layout_512(table):
    enc = SceneEncoder(SceneEncoderConfig(), 512, table)
    assert enc.shares == {"semantic": 256, "depth": 128, "color": 128}
    assert plane_widths(256, enc.cfg) == {"x": 32, "y": 64, "z": 64}
    assert plane_widths(128, enc.cfg) == {"x": 16, "y": 32, "z": 32}
    # encoder final widths as the official code: 16 x input channels
    assert enc.semantic.encoder.head[-1].out_channels == 256
    assert enc.depth.encoder.head[-1].out_channels == 16
    assert enc.color.encoder.head[-1].out_channels == 48
    _randomise(enc)
    tokens = enc(_maps(random_batch(1)))
    assert tokens.shape == (1, 8, 64) and torch.count_nonzero(tokens) > 0


def test_shared_encoder_has_no_activation_or_norm():
    enc = SharedEncoder(16, 256)
    kinds = {type(m).__name__ for m in enc.modules()} - {"SharedEncoder", "Sequential"}
    assert kinds == {"Conv2d", "MaxPool2d"}
    assert enc(torch.randn(3, 16, 81, 101)).shape == (3, 256)


def test_reduction_runs_once_per_class(table):
    enc = SceneEncoder(SceneEncoderConfig(), 512, table)
    calls = []
    enc.reduce.register_forward_hook(lambda m, inp, out: calls.append(tuple(inp[0].shape)))
    enc(_maps(random_batch(3)))
    assert calls == [(137, 384)]  # one call, on the table, not per pixel or per plane


def test_semantic_maps_gather_reduced_rows(table):
    enc = SceneEncoder(SceneEncoderConfig(), 256, table)
    batch = random_batch(2)
    sem = enc.semantic_maps(_maps(batch))
    reduced = enc.reduced_table()
    lab = batch["down_label"]
    assert sem["down"].shape == (2, 16, 101, 101)
    torch.testing.assert_close(sem["down"][1, :, 7, 9], reduced[lab[1, 7, 9]])


def test_depth_and_colour_transforms(table):
    enc = SceneEncoder(SceneEncoderConfig(), 256, table)
    batch = random_batch(1)
    batch["pos_y_depth"][0, 0, 0] = 2.04
    batch["pos_y_depth"][0, 0, 1] = 0.0
    depth = enc.depth_maps(_maps(batch))["pos_y"]
    assert depth.shape == (1, 1, 81, 101)
    assert depth[0, 0, 0, 0].item() == pytest.approx(np.exp(-(2.04**2) / 2), rel=1e-5)  # empty ray ~0.125
    assert depth[0, 0, 0, 1].item() == pytest.approx(1.0)
    color = enc.color_maps(_maps(batch))["neg_x"]
    assert color.shape == (1, 3, 81, 101) and 0 <= color.min() and color.max() <= 1
    torch.testing.assert_close(color[0, :, 3, 4], batch["neg_x_rgb"][0, 3, 4].float() / 255)


def test_planes_of_equal_shape_batched_like_one_by_one(table):
    enc = SceneEncoder(SceneEncoderConfig(), 256, table)
    _randomise(enc, 1)
    maps = _maps(random_batch(2))
    images = enc.color_maps(maps)
    joint = enc.color(images)
    single = torch.cat([enc.color.mapping[{"neg_x": "x", "pos_x": "x", "neg_y": "y", "pos_y": "y", "down": "z"}[p]](enc.color.encoder(images[p])) for p in MODEL_PLANES], 1)
    torch.testing.assert_close(joint, single, rtol=1e-4, atol=1e-5)


def test_cost_matches_the_paper_table():
    ours = scene_comprehension_cost(latent=256, table_dim=512)  # the paper's measuring setting
    for variant, paper in PAPER_GFLOPS.items():
        assert ours[variant] == pytest.approx(paper, abs=0.01), variant
    text = cost_table({"ours": dict(latent=256, table_dim=512)})
    assert "20783.78" in text and "0.49" in text
