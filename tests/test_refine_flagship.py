"""The flagship instruction through the CLI with the shipped checkpoint, seeds 0..2 (issue
14): no timeout, and every per-sample sit gate of ``ssomotion evaluate gates`` holds -- the
body ends over the sofa's seat facing its front, and no frame has the pelvis jumping or
speeding, the trunk falling back, the body in the furniture or under the floor (the gates'
own figures and penetration measure), and the feet do not glide over the floor while it
sits down (``foot_slide``)."""

from __future__ import annotations

import numpy as np
import pytest

from ssomotion.cli import main
from ssomotion.data.checks import foot_twist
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


@pytest.fixture(scope="module")
def figures_of(demo, tmp_path_factory):
    """The gates' sit figures of the flagship through the CLI, per seed (each run once)."""
    synth, measure, seat = demo
    cache: dict[int, dict[str, float]] = {}
    twist: dict[int, float] = {}

    def run(seed: int) -> dict[str, float]:
        if seed not in cache:
            out = tmp_path_factory.mktemp("flagship") / f"sit_{seed}.npz"
            assert main(["synthesize", "--instruction", FLAGSHIP, "--seed", str(seed), "-o", str(out)]) == 0
            with np.load(out) as z:
                params, actions, timeouts = z["params"], tuple(str(a) for a in z["action"]), z["timeouts"]
            assert timeouts.size == 0
            joints, verts = posed(synth.body, params)
            arrival = wm.arrival_frame(actions, "sit")
            twist[seed] = float(foot_twist(joints[arrival]).max())
            surface = wm.Surface(np.asarray(seat["polygon"], float), float(seat["height"]), np.asarray(seat["front"], float))
            cache[seed] = wm.interaction_figures("sit", joints, verts, wm.SampleInfo(False, actions), measure=measure,
                                                 fps=30, surface=surface)
        return {**cache[seed], "foot_twist": twist[seed]}

    return run


def _failed(figures: dict[str, float]) -> dict[str, float]:
    return {g.metric: round(figures[g.metric], 3) for g in GATES
            if g.task == "sit" and g.kind == "each" and not g.ok(np.array([figures[g.metric]]))[0]}


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_flagship_sit_passes_the_whole_motion_gates(seed, figures_of, capsys):
    figures = figures_of(seed)
    assert "timed out" not in capsys.readouterr().err
    assert "foot_slide" in figures
    assert not (failed := _failed(figures)), failed
    # the walk's end turns the body to sit: its feet step round with it instead of staying
    # planted while it turns over them (a standing body's feet point 5-15 degrees out)
    assert figures["foot_twist"] < 35, figures["foot_twist"]
