"""torch's intra-op thread count for a stretch of code.

Work made of many small tensor ops (forward kinematics of one body, per-point SDF samples,
Adam on a few thousand numbers) runs faster on one thread than on two: the threads only
wait for each other. Measured on this project's 2-core machine: the interaction
refinement of the flagship sit, 3.0 s on two threads and 2.1 s on one; the foot lock's
leg fit 0.75 s and 0.45 s. The denoiser's matrix products are the other way round (4.9 ms
and 6.3 ms a pass), so a rollout keeps torch's default for its rounds and narrows it for
its post-passes only.
"""

from __future__ import annotations

import contextlib
from typing import Iterator


@contextlib.contextmanager
def torch_threads(n: int = 1) -> Iterator[None]:
    """Run the body with ``torch.set_num_threads(n)``; the previous count comes back after."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(max(1, int(n)))
    try:
        yield
    finally:
        torch.set_num_threads(before)
