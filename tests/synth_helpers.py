"""A tiny random control checkpoint and the demo scene context for synthesis tests."""

from __future__ import annotations

from pathlib import Path

import torch

from ssomotion.model.checkpoint import Checkpoint, save_checkpoint, table_info
from ssomotion.model.config import DenoiserConfig, DiffusionConfig, ModelConfig
from ssomotion.model.denoiser import SSOMotionModel
from ssomotion.semantics.table import default_table


def tiny_checkpoint(path: Path, body_description: str = "built-in mannequin (not SMPL-X)") -> Path:
    """A randomly initialised control-stage model (latent 64, 2 layers) saved at ``path``."""
    torch.manual_seed(0)
    table = default_table()
    cfg = ModelConfig(denoiser=DenoiserConfig(latent=64, ff=128, layers=2, heads=4), control=True, preset="tiny")
    model = SSOMotionModel(cfg, torch.as_tensor(table.embeddings.copy()))
    ckpt = Checkpoint(stage="control", step=0, model_cfg=cfg, diffusion_cfg=DiffusionConfig(), table=table_info(table),
                      body_model=body_description, model_state=model.state_dict())
    return save_checkpoint(path, ckpt)
