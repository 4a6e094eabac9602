"""Start-up behaviour (issue 16, item 5): checks that need no model fail before torch loads,
and the synthesis stack does not pull in what it does not use (roma's ``torch._dynamo``).

Each case runs the CLI's ``main`` in a fresh interpreter and reports, at the moment it
returns, the exit code and which heavy libraries were imported. Speed itself is measured
by ``ssomotion bench startup``, not here.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

_PROBE = """
import json, sys
from ssomotion.cli import main
try:
    rc = main(json.loads(sys.argv[1]))
except SystemExit as e:  # argparse's own errors
    rc = e.code
heavy = ("torch", "torch._dynamo", "roma", "trimesh", "scipy", "numba", "open3d", "smplx")
print(json.dumps({"rc": rc, "loaded": [m for m in heavy if m in sys.modules]}))
"""


def _probe(argv: list[str], cwd: Path) -> tuple[dict, str]:
    proc = subprocess.run([sys.executable, "-c", _PROBE, json.dumps(argv)], cwd=cwd, capture_output=True,
                          text=True, timeout=300)
    return json.loads(proc.stdout.strip().splitlines()[-1]), proc.stderr.strip()


@pytest.mark.parametrize("argv, message", [
    (["--instruction", "flibber"], 'could not understand "flibber"'),
    (["--instruction", "walk to the sofa, then fly over the moon"], 'could not understand "fly over the moon"'),
    (["--instruction", "   "], "empty instruction"),
    (["missing_room.ply", "--instruction", "walk to the bed"], "missing_room.ply: no such file"),
    (["--instruction", "walk to the bed", "--checkpoint", "nope.pt"], "nope.pt: no such checkpoint"),
    (["--instruction", "walk to the bed", "--steps", "0"], "--steps 0: both must be >= 1"),
    (["--instruction", "walk to the bed", "--start", "1"], "--start 1: expected X Y"),
    (["--instruction", "walk to the bed", "--no-such-flag"], "unrecognized arguments: --no-such-flag"),
    # the demo room's objects: the room is built (numpy, scipy.ndimage for its objects), the model is not loaded
    (["--instruction", "walk to the piano, then sit on it"], "demo_room has no 'piano'; it has armchair (#3, #4)"),
    (["--instruction", "sit on #99"], "demo_room has no object #99"),
])
@pytest.mark.slow
def test_synthesize_input_errors_come_before_torch(argv, message, tmp_path):
    res, err = _probe(["synthesize", *argv, "-o", str(tmp_path / "m.npz")], tmp_path)
    assert res["rc"] == 2, err
    lines = err.splitlines()
    assert message in lines[-1] and (len(lines) == 1 or lines[0].startswith("usage:")), err  # argparse: usage first
    assert "torch" not in res["loaded"] and "trimesh" not in res["loaded"], res
    if "demo_room" not in message:  # the wording, the counts and the files need not even the scene stack
        assert "scipy" not in res["loaded"], res
    assert list(tmp_path.iterdir()) == []  # nothing written


@pytest.mark.slow
def test_synthesis_stack_does_not_import_roma_or_dynamo(tmp_path):
    code = ("import sys, ssomotion.synthesis.api, ssomotion.synthesis.rollout, ssomotion.body.motion; "
            "print(sorted(m for m in ('roma', 'torch._dynamo', 'numba') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


@pytest.mark.slow
def test_bench_startup_prints_both_import_times(capsys):
    """The benchmark's JSON line: both medians, their difference and ratio, and the probe's
    module list without roma / torch._dynamo (the numbers themselves are not judged here)."""
    from ssomotion.cli import main

    assert main(["bench", "startup", "--repeats", "1", "--json"]) == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert res["torch_import_s"] > 0 and res["synthesize_imports_s"] > 0
    assert res["difference_of_medians_s"] == pytest.approx(res["synthesize_imports_s"] - res["torch_import_s"], abs=2e-3)
    assert 0 < res["extra_runs_s"][0] < res["synthesize_runs_s"][0]  # the paired extra: the total less its own torch
    assert res["met"] == (res["extra_s"] <= res["target_extra_s"])
    assert res["modules"] > 100 and not res["torch_dynamo"] and not res["roma"]
    assert not res["numba"]  # the tri-planes are numpy: no JIT compiler loads (it cost 0.6-0.8 s a process)
    assert not res["trimesh"]  # the demo room's primitives are built with numpy (scene/primitives.py)
    assert "torch" not in res["heaviest_beyond_torch_s"]
