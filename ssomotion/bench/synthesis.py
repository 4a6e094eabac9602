"""Synthesis speed: one 30-frame round end to end (maps, scene encoder, sampling, guidance)
at 1000 / 50 / 20 steps, and the real-time factor of a whole rollout on the demo room.

The timed round is the instruction's first, a walk. Walks get no per-step guidance by
default (:attr:`~ssomotion.model.config.GuidanceConfig.step_actions`), so the round timings
give it the per-step guidance of every action -- what a sit, stand-up or lie round pays --
and ``round_ms_50_walk`` times the default walk round beside them."""

from __future__ import annotations

import statistics
import time
from pathlib import Path

from ssomotion.conventions import DEFAULT_STEPS
from ssomotion.model.config import ACTIONS, GuidanceConfig
from ssomotion.synthesis.events import RoundDone
from ssomotion.synthesis.rollout import RolloutConfig

BENCH_INSTRUCTION = "walk to the sofa, then sit on it"


def time_round(synth, ctx, steps: int, guidance: bool = True, seed: int = 0, via: str | None = None,
               every_action: bool = True) -> float:
    """Seconds from planning to the first finished round (``every_action``: with the per-step
    guidance of every action, as a sit / lie round pays it; else the default walk round)."""
    t0 = time.perf_counter()
    cfg = RolloutConfig(steps=steps, guidance=guidance, seed=seed, guidance_via=via)
    rollout, _ = synth.rollout(ctx, BENCH_INSTRUCTION, None, cfg)
    if every_action:
        rollout.guidance_config = GuidanceConfig(step_actions=ACTIONS)
    events = iter(rollout)
    for ev in events:
        if isinstance(ev, RoundDone):
            break
    events.close()
    return time.perf_counter() - t0


def time_rollout(synth, ctx, steps: int = DEFAULT_STEPS) -> tuple[float, float]:
    """(seconds of motion, seconds of wall time) for the whole bench instruction."""
    t0 = time.perf_counter()
    rollout, _ = synth.rollout(ctx, BENCH_INSTRUCTION, None, RolloutConfig(steps=steps))
    result = rollout.run()
    return result.params.shape[1] / result.fps, time.perf_counter() - t0


def run_synthesis_bench(checkpoint: Path | None = None, repeats: int = 3, long_steps: int = 1000) -> dict:
    from ssomotion.synthesis.api import Synthesizer

    synth = Synthesizer(checkpoint)
    ctx = synth.prepare(None)
    time_round(synth, ctx, 2)  # warm-up: kernels, caches
    out = {"checkpoint": synth.checkpoint.name}
    for steps, n in ((long_steps, 1), (50, repeats), (20, repeats)):
        out[f"round_ms_{steps}"] = round(1e3 * statistics.median(time_round(synth, ctx, steps, seed=i) for i in range(n)), 1)
    # side by side at 50 steps: the official guidance (extra denoiser pass) and none
    out["round_ms_50_via_model"] = round(1e3 * statistics.median(time_round(synth, ctx, 50, seed=i, via="model") for i in range(repeats)), 1)
    out["round_ms_50_unguided"] = round(1e3 * statistics.median(time_round(synth, ctx, 50, guidance=False, seed=i) for i in range(repeats)), 1)
    out["round_ms_50_walk"] = round(1e3 * statistics.median(time_round(synth, ctx, 50, seed=i, every_action=False) for i in range(repeats)), 1)
    out["guidance_via"] = GuidanceConfig.via
    motion_s, wall_s = time_rollout(synth, ctx, 50)
    out["rollout_motion_s"] = round(motion_s, 2)
    out["rollout_wall_s"] = round(wall_s, 2)
    out["rtf_50"] = round(motion_s / wall_s, 3)
    return out
