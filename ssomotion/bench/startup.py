"""Start-up cost of ``ssomotion synthesize``: its imports next to torch's own, side by side.

1. A probe interpreter runs ``synthesize``'s real path (:func:`ssomotion.commands.synthesize.start`
   on the demo room, then the rollout up to its first ``RoundStarted`` event) and records
   the modules loaded by then, in the order they were imported.
2. Fresh interpreters, alternating, time (wall clock, seconds, inside the interpreter so
   its own start-up is left out) ``import torch`` alone and the import of the recorded
   modules. The synthesize interpreter imports torch first and times it apart from the
   rest, so each of its runs splits into torch's share and the extra (paired, in one
   process: the machine's noise between interpreters, often 0.5 s on torch alone, is not
   in it). The target is ``median(extra) <= 0.5 s``; the medians of both interpreters'
   totals are printed beside it.
3. One more interpreter imports the recorded modules under ``python -X importtime``; the
   cumulative import times of the top-level packages other than torch show where the
   difference goes.
"""

from __future__ import annotations

import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

#: The start-up target: synthesize's imports may cost this much more than torch's, seconds.
TARGET_EXTRA_S = 0.5

_PROBE = """
import json, sys
from ssomotion.cli import build_parser
from ssomotion.commands import synthesize
from ssomotion.synthesis.events import RoundStarted

args = build_parser().parse_args(["synthesize", "--instruction", sys.argv[1], "-o", sys.argv[2]])
started = synthesize.start(args, echo=lambda line: None)
for event in started.rollout:
    if isinstance(event, RoundStarted):
        break
print(json.dumps([name for name in sys.modules if name != "__main__"]))
"""

_TIMED = """
import importlib, json, sys, time
names = json.loads(open(sys.argv[1]).read())
t0 = time.perf_counter()
import torch
t_torch = time.perf_counter() - t0
failed = 0
for name in names:
    try:
        importlib.import_module(name)
    except Exception:
        failed += 1
print(json.dumps({"seconds": time.perf_counter() - t0, "torch_seconds": t_torch, "failed": failed}))
"""


@dataclass(frozen=True)
class StartupBenchConfig:
    """``repeats`` fresh interpreters per side (alternating); the instruction the probe
    synthesises in the demo room."""

    repeats: int = 5
    instruction: str = "walk to the bed"


def _python(args: list[str], timeout: float = 600.0, importtime: bool = False) -> subprocess.CompletedProcess:
    cmd = [sys.executable, *(["-X", "importtime"] if importtime else []), *args]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    if proc.returncode != 0:
        tail = proc.stderr.strip().splitlines()[-1:] or ["(no output)"]
        raise RuntimeError(f"{' '.join(cmd[:4])} ... failed with {proc.returncode}: {tail[0]}")
    return proc


def modules_before_first_round(instruction: str, workdir: Path) -> list[str]:
    """Module names ``synthesize`` has imported when its first round starts, in import order."""
    proc = _python(["-c", _PROBE, instruction, str(workdir / "probe.npz")])
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _time_torch() -> float:
    """Seconds one fresh interpreter spends on ``import torch`` alone."""
    proc = _python(["-c", "import time; t0 = time.perf_counter(); import torch; print(time.perf_counter() - t0)"])
    return float(proc.stdout.strip().splitlines()[-1])


def _time_imports(names_file: Path) -> tuple[float, float]:
    """One fresh interpreter importing torch, then ``names_file``'s modules: (total, torch's
    share) in seconds."""
    proc = _python(["-c", _TIMED, str(names_file)])
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    return float(res["seconds"]), float(res["torch_seconds"])


def heaviest_packages(names_file: Path, top: int = 8) -> dict[str, float]:
    """Top-level packages other than torch by their modules' own import time (seconds, the
    "self" column of ``-X importtime``, which adds its own overhead), largest first. Torch
    is imported first and the lines up to its own (numpy, cuda, ... that torch imports) are
    left out, so what is listed comes on top of it."""
    proc = _python(["-c", "import torch\n" + _TIMED, str(names_file)], importtime=True)
    per_package: dict[str, float] = defaultdict(float)
    after_torch = False
    for line in proc.stderr.splitlines():
        m = re.match(r"import time:\s+(\d+) \|\s+\d+ \|( +)(\S+)$", line)
        if m and after_torch:
            per_package[m.group(3).split(".")[0]] += int(m.group(1)) / 1e6
        elif m and m.group(3) == "torch" and len(m.group(2)) == 1:
            after_torch = True
    ranked = sorted(((k, v) for k, v in per_package.items() if k not in ("torch", "torchgen")), key=lambda kv: -kv[1])
    return {k: round(v, 3) for k, v in ranked[:top]}


def run_startup_bench(cfg: StartupBenchConfig = StartupBenchConfig(), progress: bool = True) -> dict:
    """Run the benchmark; returns the JSON-ready result (seconds)."""
    if cfg.repeats < 1:
        raise ValueError("repeats must be >= 1")
    with tempfile.TemporaryDirectory(prefix="ssomotion-startup-") as tmp:
        workdir = Path(tmp)
        if progress:
            print(f"probe: synthesize {cfg.instruction!r} in the demo room up to its first round ...", flush=True)
        names = modules_before_first_round(cfg.instruction, workdir)
        names_file = workdir / "modules.json"
        names_file.write_text(json.dumps(names))
        torch_s, synth_s, extra_s = [], [], []
        for i in range(cfg.repeats):
            torch_s.append(_time_torch())
            total, own_torch = _time_imports(names_file)
            synth_s.append(total)
            extra_s.append(total - own_torch)
            if progress:
                print(f"  run {i + 1}/{cfg.repeats}: torch {torch_s[-1]:.2f} s, synthesize {synth_s[-1]:.2f} s "
                      f"(of which torch {own_torch:.2f} s, extra {extra_s[-1]:.2f} s)", flush=True)
        heavy = heaviest_packages(names_file)
    t, s, extra = statistics.median(torch_s), statistics.median(synth_s), statistics.median(extra_s)
    roots = sorted({n.split(".")[0] for n in names})
    return {
        "torch_import_s": round(t, 3), "synthesize_imports_s": round(s, 3),
        "extra_s": round(extra, 3), "difference_of_medians_s": round(s - t, 3), "ratio": round(s / t, 3),
        "target_extra_s": TARGET_EXTRA_S, "met": bool(extra <= TARGET_EXTRA_S), "repeats": cfg.repeats,
        "torch_runs_s": [round(v, 3) for v in torch_s], "synthesize_runs_s": [round(v, 3) for v in synth_s],
        "extra_runs_s": [round(v, 3) for v in extra_s],
        "modules": len(names), "packages": len(roots),
        "torch_dynamo": "torch._dynamo" in names, "roma": "roma" in names, "trimesh": "trimesh" in names,
        "numba": "numba" in names,
        "heaviest_beyond_torch_s": heavy,
    }
