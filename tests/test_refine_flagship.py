"""The flagship instruction through the CLI with the shipped checkpoint, seeds 0..2 (issue
14): no timeout, and every per-sample sit gate of ``ssomotion evaluate gates`` holds -- the
body ends over the sofa's seat facing its front, and no frame has the pelvis jumping or
speeding, the trunk falling back, the body in the furniture or under the floor (the gates'
own figures and penetration measure)."""

from __future__ import annotations

import numpy as np
import pytest

from ssomotion.cli import main
from ssomotion.evaluation import whole_motion as wm
from ssomotion.evaluation.gates import GATES
from ssomotion.evaluation.scoring import posed
from ssomotion.penetration import PenetrationMeasure
from ssomotion.synthesis.api import DEFAULT_CHECKPOINT, Synthesizer

FLAGSHIP = "walk to the sofa, then sit on it"

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(not DEFAULT_CHECKPOINT.is_file(), reason="the shipped checkpoint is missing")]


@pytest.fixture(scope="module")
def demo():
    synth = Synthesizer()
    ctx = synth.prepare(None)
    _, plan = synth.rollout(ctx, FLAGSHIP)  # planned only, not run
    return synth, PenetrationMeasure.of_scene(ctx.occ, ctx.scene), plan[-1].target.surface


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_flagship_sit_passes_the_whole_motion_gates(seed, demo, tmp_path, capsys):
    synth, measure, seat = demo
    out = tmp_path / f"sit_{seed}.npz"
    assert main(["synthesize", "--instruction", FLAGSHIP, "--seed", str(seed), "-o", str(out)]) == 0
    assert "timed out" not in capsys.readouterr().err
    with np.load(out) as z:
        params, actions, timeouts = z["params"], tuple(str(a) for a in z["action"]), z["timeouts"]
    assert timeouts.size == 0
    joints, verts = posed(synth.body, params)
    surface = wm.Surface(np.asarray(seat["polygon"], float), float(seat["height"]), np.asarray(seat["front"], float))
    figures = wm.interaction_figures("sit", joints, verts, wm.SampleInfo(False, actions), measure=measure, fps=30,
                                     surface=surface)
    failed = {g.metric: round(figures[g.metric], 3) for g in GATES
              if g.task == "sit" and g.kind == "each" and not g.ok(np.array([figures[g.metric]]))[0]}
    assert not failed, failed
