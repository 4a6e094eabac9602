"""``ssomotion bench viewer``: the real command, on the test display and on a private Xvfb
it starts itself. Only the report is checked here (the timing targets are for the bench)."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
ARGS = ["-m", "ssomotion", "bench", "viewer", "--frames", "5", "--panel-repeats", "3"]


def _need(ok: bool, why: str) -> None:
    if ok:
        return
    if os.environ.get("CI"):
        pytest.fail(why + "; under CI the viewer bench must run")
    pytest.skip(why)


def _check_report(line: str) -> dict:
    res = json.loads(line)
    for key in ("fps", "panels_ms", "frame_ms"):
        assert isinstance(res[key], (int, float)) and res[key] > 0, key
    assert res["resolution"] == [1280, 800] and res["frames"] == 5
    assert res["targets"] == {"fps": 15.0, "panels_ms": 10.0}
    assert res["scene"] == "demo_room" and res["motion_frames"] > 30
    assert set(res["stages_ms"]) >= {"body", "maps", "render", "events", "total"}
    return res


@pytest.mark.slow
def test_bench_viewer_json_on_the_display():
    _need(bool(os.environ.get("DISPLAY")), "no X display (run the tests under scripts/with-display.sh)")
    env = dict(os.environ, QT_QPA_PLATFORM="xcb")
    r = subprocess.run([sys.executable, *ARGS, "--json"], cwd=REPO, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    lines = r.stdout.strip().splitlines()
    assert len(lines) == 1  # --json: only the JSON line
    _check_report(lines[-1])


@pytest.mark.slow
def test_bench_viewer_starts_its_own_xvfb_without_a_display():
    _need(shutil.which("Xvfb") is not None, "Xvfb is not installed")
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "QT_QPA_PLATFORM")}
    r = subprocess.run([sys.executable, *ARGS], cwd=REPO, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    out = r.stdout
    m = re.search(r"started a private Xvfb on :(\d+) \(pid (\d+)\)", out)
    assert m, out
    assert "playback" in out and "fps" in out and "map panels" in out  # the human summary
    _check_report(out.strip().splitlines()[-1])
    with pytest.raises(ProcessLookupError):  # and stopped it afterwards
        os.kill(int(m.group(2)), 0)
