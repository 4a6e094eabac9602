"""Speed of the model on this machine: a training step, and sampling.

:func:`time_train_step` times one optimisation step (forward, losses with the FK velocity
term, backward, AdamW) on a random batch in the corpus layout; :func:`time_sampling` times
a whole respaced reverse process, optionally with scene guidance. Both return the median
over ``repeats`` after one warm-up run. :func:`speed_report` prints a small table.
"""

from __future__ import annotations

import statistics
import time

import numpy as np
import torch

from ssomotion.conventions import DEFAULT_STEPS
from ssomotion.model.config import ACTIONS, DiffusionConfig, GuidanceConfig, ModelConfig, SamplerConfig
from ssomotion.model.denoiser import SSOMotionModel
from ssomotion.model.diffusion import GaussianDiffusion
from ssomotion.model.inputs import ModelInput
from ssomotion.train.loop import TrainConfig, train_step
from ssomotion.train.synthetic import random_batch


def _model(preset: str, control: bool, device: str) -> SSOMotionModel:
    from ssomotion.semantics.table import default_table

    table = default_table()
    cfg = ModelConfig.from_preset(preset, control=control, table_dim=table.dim, num_classes=len(table))
    return SSOMotionModel(cfg, torch.tensor(np.array(table.embeddings)) if control else None).to(device)


def _median(fn, repeats: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        if torch.cuda.is_available():
            torch.cuda.synchronize()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def time_train_step(preset: str = "small", batch_size: int = 64, stage: str = "control", repeats: int = 3,
                    body=None, device: str = "cpu", scene_fraction: float = 7 / 8) -> float:
    """Median seconds of one training step of ``stage`` on a batch of ``batch_size`` (for
    ``control``, ``scene_fraction`` of the samples carry a scene, as the 7:1 mix)."""
    from ssomotion.body.model import default_body_model

    body = (body or default_body_model()).to(device)
    model = _model(preset, stage == "control", device).train()
    batch = {k: v.to(device) for k, v in random_batch(batch_size).items()}
    batch["scene_valid"] = (torch.arange(batch_size, device=device) < round(scene_fraction * batch_size)).float()
    opt = torch.optim.AdamW(model.parameters(), lr=1e-5)
    diffusion = GaussianDiffusion(DiffusionConfig())
    cfg = TrainConfig(stage=stage, batch_size=batch_size, device=device)
    return _median(lambda: train_step(model, diffusion, batch, body, opt, cfg), repeats)


def time_sampling(preset: str = "small", steps: int = DEFAULT_STEPS, batch_size: int = 1, guided: bool = False, repeats: int = 1,
                  body=None, device: str = "cpu", method: str = "ddpm") -> float:
    """Median seconds of a whole ``steps``-step reverse process (scene encoding included;
    with ``guided``, DIP guidance for the sit action against a box SDF)."""
    model = _model(preset, True, device).eval()
    inputs = ModelInput.from_batch(random_batch(batch_size)).to(device)
    diffusion = GaussianDiffusion(DiffusionConfig())
    guidance = None
    if guided:
        from ssomotion.body.model import default_body_model
        from ssomotion.model.guidance import BodyPoints, GuidanceTargets, SceneGuidance
        from ssomotion.model.sdf import SceneSDF, signed_distance

        body = (body or default_body_model()).to(device)
        solid = np.zeros((40, 40, 30), bool)
        solid[15:25, 15:25, :12] = True  # a 0.4 m box in front of the pelvis
        sdf = SceneSDF(signed_distance(solid, 0.04), np.array([-0.8, -0.8, -0.6]), 0.04)
        sit = torch.full((batch_size,), ACTIONS.index("sit"), device=device)
        guidance = SceneGuidance(GuidanceConfig(), BodyPoints(body), GuidanceTargets(action=sit, sdf=sdf, floor_z=torch.zeros(batch_size)))

    def run() -> None:
        with torch.no_grad():
            cond = model.encode_conditions(inputs)
        diffusion.sample(model, cond, SamplerConfig(steps=steps, method=method), guidance=guidance)

    return _median(run, repeats)


def speed_report(batch_size: int = 64, steps: int = DEFAULT_STEPS, repeats: int = 2) -> str:
    """Training step and sampling times of both presets, as text."""
    lines = [f"threads {torch.get_num_threads()}, device cpu"]
    for preset in ("small", "paper"):
        for stage in ("base", "control"):
            s = time_train_step(preset, batch_size, stage, repeats)
            lines.append(f"{preset:5s} train {stage:7s} batch {batch_size}: {s:6.2f} s/step")
        for guided in (False, True):
            s = time_sampling(preset, steps, guided=guided, repeats=repeats)
            lines.append(f"{preset:5s} sample {steps} steps{' guided' if guided else '       '}: {s:6.2f} s")
    return "\n".join(lines)


if __name__ == "__main__":
    print(speed_report())
