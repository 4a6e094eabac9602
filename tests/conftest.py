"""Shared test helpers: where ../shared/data lives, and the skip-unless-CI rule for it."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("SSOMOTION_SHARED", REPO.parent / "shared"))
MOCAP = SHARED / "data" / "mocap"


def require_shared(path: Path) -> Path:
    """Return ``path`` inside ../shared; skip when it is absent, but fail under CI."""
    if not path.exists():
        msg = f"shared data not found: {path}"
        if os.environ.get("CI"):
            pytest.fail(msg + " (CI must have ../shared beside the clone)")
        pytest.skip(msg)
    return path


def pytest_configure(config) -> None:
    """One torch intra-op thread for the whole run: the test machine's two cores are
    shared (and CI runs on the same kind), and contended OpenMP threads make the many
    small tensor ops of these tests several times slower."""
    import torch

    torch.set_num_threads(1)


@pytest.fixture
def mocap_dir() -> Path:
    return require_shared(MOCAP)
