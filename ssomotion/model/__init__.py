"""The SSOMotion model: scene encoder, hint blocks, base + control transformer, diffusion,
scene guidance (SDF), checkpoints and the cost table.

Typical use::

    model, ckpt = load_model("assets/checkpoints/control.pt")
    diffusion = GaussianDiffusion(ckpt.diffusion_cfg)
    inputs = ModelInput.from_batch(batch)  # or round_input(...): see ssomotion.model.inputs
    for step in diffusion.denoise(model, inputs, SamplerConfig(steps=50)):
        show(step.t, step.x_t, step.x0)
"""

from ssomotion.model.checkpoint import Checkpoint, build_model, load_model, read_checkpoint, save_checkpoint
from ssomotion.model.config import (
    ACTIONS,
    PRESETS,
    DenoiserConfig,
    DiffusionConfig,
    GuidanceConfig,
    ModelConfig,
    SamplerConfig,
    SceneEncoderConfig,
    TermWeights,
)
from ssomotion.model.denoiser import Conditions, SSOMotionModel
from ssomotion.model.diffusion import DenoiseStep, GaussianDiffusion
from ssomotion.model.guidance import BodyPoints, GuidanceTargets, SceneGuidance
from ssomotion.model.inputs import ModelInput, round_input
from ssomotion.model.sdf import SceneSDF

__all__ = [
    "ACTIONS", "PRESETS", "DenoiserConfig", "DiffusionConfig", "GuidanceConfig", "ModelConfig", "SamplerConfig",
    "SceneEncoderConfig", "TermWeights", "Conditions", "SSOMotionModel", "DenoiseStep", "GaussianDiffusion",
    "BodyPoints", "GuidanceTargets", "SceneGuidance", "SceneSDF", "Checkpoint", "build_model", "load_model",
    "read_checkpoint", "save_checkpoint", "ModelInput", "round_input",
]
