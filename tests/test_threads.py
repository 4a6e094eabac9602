"""torch_threads: the count inside, and the previous one back after, also on an error."""

from __future__ import annotations

import pytest
import torch

from ssomotion.threads import torch_threads


def test_thread_count_is_narrowed_and_restored():
    before = torch.get_num_threads()
    with torch_threads(1):
        assert torch.get_num_threads() == 1
    assert torch.get_num_threads() == before
    with pytest.raises(RuntimeError, match="boom"):
        with torch_threads(1):
            raise RuntimeError("boom")
    assert torch.get_num_threads() == before
