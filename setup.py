"""Build hook: the wheel carries the repository's top-level ``assets/`` as the package data
``ssomotion/assets`` (read through :mod:`ssomotion.paths`). Metadata lives in pyproject.toml."""

from __future__ import annotations

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ASSETS = Path(__file__).resolve().parent / "assets"
#: What the package needs at run time (the label tables, the checkpoints and their cards).
ASSET_PATTERNS = ("label_tables/*.json", "label_tables/*.npy", "label_tables/*.md",
                  "checkpoints/*.pt", "checkpoints/*.md", "checkpoints/*.png")


class BuildPyWithAssets(build_py):
    """``build_py`` that also copies :data:`ASSET_PATTERNS` from ``assets/`` into
    ``<build>/ssomotion/assets`` (not for editable installs, which read the checkout's)."""

    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):
            return
        target = Path(self.build_lib) / "ssomotion" / "assets"
        for pattern in ASSET_PATTERNS:
            for src in sorted(ASSETS.glob(pattern)):
                dst = target / src.relative_to(ASSETS)
                dst.parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(src, dst)


setup(cmdclass={"build_py": BuildPyWithAssets})
