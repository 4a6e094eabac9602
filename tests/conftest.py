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
    # torch._dynamo pulls in triton, whose LLVM crashes the process when it is loaded after
    # Mesa's llvmpipe (an OpenGL context of a viewer or rendering test): the foot lock's Adam
    # and torch.utils.flop_counter import it late, so it is imported here, before any context
    # (as viewer.body.preload does for the viewer itself)
    import torch._dynamo  # noqa: F401


@pytest.fixture(scope="session")
def tiny_ckpt(tmp_path_factory) -> Path:
    """One tiny random control checkpoint (:func:`synth_helpers.tiny_checkpoint`) for the
    whole test run; tests read it and never change it."""
    from synth_helpers import tiny_checkpoint

    return tiny_checkpoint(tmp_path_factory.mktemp("ckpt") / "tiny.pt")


@pytest.fixture
def mocap_dir() -> Path:
    return require_shared(MOCAP)


@pytest.fixture
def terminal_sigint():
    """SIGINT handled as in a terminal (Python's KeyboardInterrupt) for the test, whatever a
    library loaded earlier in this process left installed; restored afterwards."""
    import signal

    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, before)
