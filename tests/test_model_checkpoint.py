"""Checkpoints: round trip, and one clear error for a wrong table, wrong dims or a bad file."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from ssomotion.model.inputs import ModelInput
from ssomotion.errors import InputFileError, SSOMotionError
from ssomotion.model.checkpoint import Checkpoint, build_model, check_config, load_model, read_checkpoint, save_checkpoint, table_info
from ssomotion.model.config import PRESETS, DiffusionConfig, ModelConfig, replace
from ssomotion.model.denoiser import SSOMotionModel
from ssomotion.semantics.table import LabelTable, default_table
from ssomotion.train.synthetic import random_batch



def tiny(control: bool = True) -> ModelConfig:
    return ModelConfig(denoiser=replace(PRESETS["small"], latent=64, ff=128, layers=2), preset="tiny", control=control)


def _save(path, model: SSOMotionModel, table: LabelTable, **kw) -> Checkpoint:
    ckpt = Checkpoint(
        stage="control" if model.cfg.control else "base", step=12, model_cfg=model.cfg, diffusion_cfg=DiffusionConfig(),
        table=table_info(table), body_model="built-in mannequin (not SMPL-X)", corpus_hash="abc123",
        model_state=model.state_dict(), **kw,
    )  # fmt: skip
    save_checkpoint(path, ckpt)
    return ckpt


def _other_table(base: LabelTable, dim: int | None = None, encoder: str | None = None) -> LabelTable:
    dim = dim or base.dim
    emb = np.random.default_rng(0).normal(size=(len(base), dim)).astype(np.float32)
    return dataclasses.replace(base, dim=dim, embeddings=emb, encoder=encoder or base.encoder)


def test_round_trip_gives_the_same_outputs(tmp_path):
    table = default_table()
    torch.manual_seed(0)
    model = SSOMotionModel(tiny(), torch.tensor(np.array(table.embeddings))).eval()
    with torch.no_grad():
        for p in model.control.zero_linears.parameters():
            p.normal_(0, 0.02)  # a non-trivial control branch
    _save(tmp_path / "m.pt", model, table)
    loaded, ckpt = load_model(tmp_path / "m.pt")
    assert ckpt.step == 12 and ckpt.model_cfg == model.cfg and ckpt.diffusion_cfg == DiffusionConfig()
    assert ckpt.table["vocabulary_hash"] == table.vocabulary_hash and ckpt.table["encoder"] == "minilm"
    assert ckpt.corpus_hash == "abc123" and "mannequin" in ckpt.body_model
    x, t = torch.randn(2, 30, 69), torch.tensor([3, 700])
    batch = random_batch(2)
    with torch.no_grad():
        torch.testing.assert_close(loaded(x, t, loaded.encode_conditions(ModelInput.from_batch(batch))), model(x, t, model.encode_conditions(ModelInput.from_batch(batch))), rtol=0, atol=0)
    assert not any(k.endswith(".table") for k in ckpt.model_state)  # the table is referenced, not copied


def test_ema_weights_preferred(tmp_path):
    table = default_table()
    model = SSOMotionModel(tiny(control=False))
    ema = {k: torch.zeros_like(v) for k, v in model.state_dict().items()}
    _save(tmp_path / "e.pt", model, table, ema_state=ema)
    assert torch.count_nonzero(build_model(read_checkpoint(tmp_path / "e.pt")).base.output.weight) == 0
    assert torch.count_nonzero(build_model(read_checkpoint(tmp_path / "e.pt"), use_ema=False).base.output.weight) > 0


@pytest.mark.parametrize("change", ["embeddings", "dim", "encoder"])
def test_label_table_mismatch_is_one_clear_error(tmp_path, change):
    table = default_table()
    model = SSOMotionModel(tiny(), torch.tensor(np.array(table.embeddings)))
    _save(tmp_path / "m.pt", model, table)
    other = {"embeddings": _other_table(table), "dim": _other_table(table, dim=512), "encoder": _other_table(table, encoder="clip")}[change]
    with pytest.raises(InputFileError, match="label table mismatch") as e:
        load_model(tmp_path / "m.pt", table=other)
    assert str(tmp_path / "m.pt") in str(e.value) and "\n" not in str(e.value)


def test_dims_mismatch_errors(tmp_path):
    table = default_table()
    model = SSOMotionModel(tiny(control=False))
    ckpt = _save(tmp_path / "m.pt", model, table)
    with pytest.raises(InputFileError, match="model dimensions differ.*latent: checkpoint 64 vs 256"):
        check_config(read_checkpoint(tmp_path / "m.pt"), ModelConfig.from_preset("small"))
    # weights that do not fit the recorded config
    bad = dataclasses.replace(ckpt, model_state={**ckpt.model_state, "base.output.weight": torch.zeros(69, 32)})
    save_checkpoint(tmp_path / "bad.pt", bad)
    with pytest.raises(InputFileError, match="weights do not fit the model.*base.output.weight"):
        load_model(tmp_path / "bad.pt")


def test_unreadable_files(tmp_path):
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(InputFileError, match="not a readable checkpoint"):
        read_checkpoint(tmp_path / "junk.pt")
    torch.save({"format": "something/1"}, tmp_path / "other.pt")
    with pytest.raises(InputFileError, match="not an ssomotion model checkpoint"):
        read_checkpoint(tmp_path / "other.pt")
    with pytest.raises(SSOMotionError, match="no such checkpoint"):
        read_checkpoint(tmp_path / "missing.pt")


def test_writes_are_atomic(tmp_path, monkeypatch):
    table = default_table()
    model = SSOMotionModel(tiny(control=False))
    _save(tmp_path / "m.pt", model, table)
    before = (tmp_path / "m.pt").read_bytes()

    def boom(*a, **k):
        raise RuntimeError("disk full")

    monkeypatch.setattr(torch, "save", boom)
    with pytest.raises(RuntimeError):
        _save(tmp_path / "m.pt", model, table)
    assert (tmp_path / "m.pt").read_bytes() == before and [p.name for p in tmp_path.iterdir()] == ["m.pt"]
