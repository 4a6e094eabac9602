"""Checkpoint export and the checkpoint the project ships (assets/checkpoints)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ssomotion.cli import main
from ssomotion.model.checkpoint import Checkpoint, read_checkpoint, save_checkpoint
from ssomotion.synthesis.api import DEFAULT_CHECKPOINT


def test_export_keeps_ema_weights_and_drops_training_state(tmp_path, tiny_ckpt):
    src = read_checkpoint(tiny_ckpt)
    ema = {k: v + 1.0 if v.is_floating_point() else v for k, v in src.model_state.items()}
    full = Checkpoint(**{**src.__dict__, "ema_state": ema, "optimizer_state": {"state": {}, "param_groups": []}, "path": None})
    save_checkpoint(tmp_path / "full.pt", full)
    assert main(["train", "export", str(tmp_path / "full.pt"), "-o", str(tmp_path / "slim.pt")]) == 0
    slim = read_checkpoint(tmp_path / "slim.pt")
    assert slim.optimizer_state is None and slim.ema_state is None and slim.train["weights"] == "ema"
    k = next(k for k, v in src.model_state.items() if v.is_floating_point())
    torch.testing.assert_close(slim.model_state[k], src.model_state[k] + 1.0)


def test_shipped_checkpoint_loads_and_has_a_model_card():
    assert DEFAULT_CHECKPOINT.is_file(), f"{DEFAULT_CHECKPOINT} is missing"
    ck = read_checkpoint(DEFAULT_CHECKPOINT)
    assert ck.stage == "control" and ck.model_cfg.control and ck.step > 0
    assert "mannequin" in ck.body_model and ck.corpus_hash
    card = (DEFAULT_CHECKPOINT.parent / "MODEL_CARD.md").read_text()
    assert ck.corpus_hash in card and "synthetic" in card.lower() and "mannequin" in card.lower()
    from ssomotion.synthesis.api import Synthesizer, check_label_table

    check_label_table(ck.table, DEFAULT_CHECKPOINT)  # its label table is the one scene maps are read through
    synth = Synthesizer()
    assert np.isfinite(sum(float(p.abs().sum()) for p in synth.model.parameters()))


@pytest.mark.slow
def test_shipped_base_checkpoint_starts_control_training(tmp_path):
    """The shipped base-stage checkpoint is what `train control --base` starts from: same
    label table, body and corpus as the shipped control checkpoint, and one control step
    trains from it."""
    base_path = DEFAULT_CHECKPOINT.parent / "ssomotion_small_base.pt"
    assert base_path.is_file(), f"{base_path} is missing"
    base, control = read_checkpoint(base_path), read_checkpoint(DEFAULT_CHECKPOINT)
    assert base.stage == "base" and not base.model_cfg.control and base.step > 0
    assert (base.table, base.body_model, base.corpus_hash) == (control.table, control.body_model, control.corpus_hash)
    assert "ssomotion_small_base.pt" in (DEFAULT_CHECKPOINT.parent / "MODEL_CARD.md").read_text()
    out = tmp_path / "control"
    assert main(["train", "control", "--corpus", "synthetic:8", "--base", str(base_path), "--steps", "1",
                 "--batch-size", "2", "--threads", "1", "--quiet", "-o", str(out)]) == 0
    assert read_checkpoint(out / "last.pt").stage == "control"
