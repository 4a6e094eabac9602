"""Installable like any Python package (issue 16, item 4): a wheel built from the checkout
carries the assets, and the package installed from it into an empty folder synthesises
with the shipped checkpoint from another working directory."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
#: What a build needs from the checkout (copied, so the build leaves nothing in the clone).
SOURCES = ("ssomotion", "viewer", "assets", "pyproject.toml", "setup.py", "MANIFEST.in", "README.md")
#: Package data the wheel must carry.
ASSETS = ("checkpoints/ssomotion_small_control.pt", "checkpoints/ssomotion_small_base.pt", "checkpoints/MODEL_CARD.md",
          "checkpoints/EVALUATION.md", "label_tables/global_minilm.npy", "label_tables/global_minilm.json")

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """The wheel built from a copy of the checkout, installed with ``pip --target`` into an empty folder."""
    root = tmp_path_factory.mktemp("wheel")
    src = root / "src"
    for name in SOURCES:
        p = REPO / name
        if p.is_dir():
            shutil.copytree(p, src / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        else:
            src.mkdir(exist_ok=True)
            shutil.copy2(p, src / name)
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    # no build isolation: the build needs only setuptools, which the venv has (and no network)
    subprocess.run([*pip, "wheel", str(src), "--no-deps", "--no-build-isolation", "-w", str(root / "dist")],
                   check=True, timeout=600)
    wheel, = (root / "dist").glob("ssomotion-*.whl")
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
    missing = [a for a in ASSETS if f"ssomotion/assets/{a}" not in names]
    assert not missing, f"the wheel lacks {missing}"
    # pure Python: no machine code of this machine (the tri-plane kernels compile just in time there)
    assert not [n for n in names if "_kernels_aot" in n or n.endswith(".so")], sorted(names)
    target = root / "site"
    target.mkdir()
    subprocess.run([*pip, "install", "--no-deps", "--target", str(target), str(wheel)], check=True, timeout=600)
    return target


def _run(installed: Path, cwd: Path, *argv: str) -> subprocess.CompletedProcess:
    """``python -S -m ssomotion ARGV`` with only the installed folder and the venv's
    site-packages (for the dependencies) on the path: ``-S`` keeps the checkout's editable
    install (a ``.pth`` hook) out."""
    env = {k: v for k, v in os.environ.items() if k not in ("SSOMOTION_ASSETS", "PYTHONPATH")}
    env["PYTHONPATH"] = os.pathsep.join([str(installed), sysconfig.get_paths()["purelib"]])
    return subprocess.run([sys.executable, "-S", "-m", "ssomotion", *argv], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=900)


def test_installed_package_reads_its_own_assets(installed, tmp_path):
    code = "import ssomotion.paths as p, ssomotion.synthesis.api as a; print(p.assets_dir()); print(a.DEFAULT_CHECKPOINT)"
    env = {k: v for k, v in os.environ.items() if k != "SSOMOTION_ASSETS"}
    env["PYTHONPATH"] = os.pathsep.join([str(installed), sysconfig.get_paths()["purelib"]])
    out = subprocess.run([sys.executable, "-S", "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    assets, ckpt = (Path(line) for line in out.stdout.split())
    assert assets == installed / "ssomotion" / "assets" and ckpt.is_file() and ckpt.is_relative_to(installed)


def test_installed_package_synthesises_with_the_shipped_checkpoint(installed, tmp_path):
    proc = _run(installed, tmp_path, "synthesize", "--instruction", "walk to the bed", "--steps", "1",
                "--no-guidance", "-o", "motion.npz")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "ssomotion_small_control.pt" in proc.stdout
    with np.load(tmp_path / "motion.npz") as z:
        assert Path(str(z["checkpoint"])).is_relative_to(installed)  # the packaged checkpoint, not the checkout's
        assert z["joints"].shape[0] > 30 and np.isfinite(z["joints"]).all()


def test_installed_package_computes_triplanes(installed, tmp_path):
    proc = _run(installed, tmp_path, "scene", "generate", "--kind", "demo", "-o", "room")
    assert proc.returncode == 0, proc.stderr[-2000:]
    proc = _run(installed, tmp_path, "triplane", "room/demo_room.ply", "--pelvis", "0", "0", "0.93",
                "-o", "sheet.png", "--npz", "maps.npz")
    assert proc.returncode == 0, proc.stderr[-2000:]
    with np.load(tmp_path / "maps.npz") as z:
        assert z["down_depth"].shape == (101, 101)
    assert (tmp_path / "sheet.png").stat().st_size > 10_000
