"""The flagship instruction through the CLI with the shipped checkpoint, seeds 0..2 (issue
14): no timeout, the body ends over the sofa's seat facing its front, and no frame has the
pelvis jumping, the body in the furniture or a sitting body under the floor."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from ssomotion.cli import main
from ssomotion.synthesis.api import DEFAULT_CHECKPOINT, Synthesizer
from ssomotion.synthesis.solid import furniture_sdf
from ssomotion.synthesis.surfaces import inside_polygon

FLAGSHIP = "walk to the sofa, then sit on it"

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(not DEFAULT_CHECKPOINT.is_file(), reason="the shipped checkpoint is missing")]


@pytest.fixture(scope="module")
def demo():
    synth = Synthesizer()
    ctx = synth.prepare(None)
    _, plan = synth.rollout(ctx, FLAGSHIP)  # planned only, not run
    return synth, ctx, plan[-1].target.surface


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_flagship_sit_passes_the_whole_motion_checks(seed, demo, tmp_path, capsys):
    synth, ctx, seat = demo
    out = tmp_path / f"sit_{seed}.npz"
    assert main(["synthesize", "--instruction", FLAGSHIP, "--seed", str(seed), "-o", str(out)]) == 0
    assert "timed out" not in capsys.readouterr().err
    with np.load(out) as z:
        params, joints, timeouts = z["params"], z["joints"], z["timeouts"]
    assert timeouts.size == 0
    end = joints[-1]
    x = end[2] - end[1]
    forward = np.array([-x[1], x[0]])  # z x (right hip - left hip)
    front = np.asarray(seat["front"], float)
    facing = math.degrees(math.acos(np.clip(forward @ front / np.linalg.norm(forward) / np.linalg.norm(front), -1, 1)))
    assert facing <= 20.0
    assert inside_polygon(end[0, :2], np.asarray(seat["polygon"], float))
    assert 0.05 <= end[0, 2] - float(seat["height"]) <= 0.25
    speed = np.linalg.norm(np.diff(joints[:, 0], axis=0), axis=1) * 30.0
    assert speed.max() <= 3.0
    with torch.no_grad():
        verts = synth.body(torch.as_tensor(params)).vertices.numpy()
    low = verts[..., 2].min(1) - ctx.floor_z
    assert low.min() >= -0.05
    assert -furniture_sdf(ctx.occ).query_np(verts[:, ::4]).min() <= 0.10
