"""Data-parallel training across processes (PyTorch DDP), started by ``torchrun``.

``torchrun --nproc_per_node N -m ssomotion train base|control ...`` runs the same command
in N processes; :func:`from_env` reads torchrun's ``RANK`` / ``WORLD_SIZE`` /
``LOCAL_RANK`` and joins the process group (NCCL on CUDA devices, gloo on the CPU). The
global batch (``--batch-size``) is split evenly over the processes, each process draws its
own diffusion timesteps and noise, DDP averages the gradients, and rank 0 alone writes
checkpoints, the loss log and the progress bar.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import torch
import torch.distributed as dist

from ssomotion.errors import ValueRangeError


@dataclass(frozen=True)
class DistInfo:
    """Where this process stands in the job: ``rank`` of ``world`` (``local_rank`` on its
    machine); ``device`` the torch device it trains on."""

    rank: int = 0
    world: int = 1
    local_rank: int = 0
    device: str = "cpu"

    @property
    def active(self) -> bool:
        return self.world > 1

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    def split_batch(self, batch_size: int) -> int:
        """This process's share of a global batch of ``batch_size``."""
        if batch_size % self.world:
            raise ValueRangeError(f"batch size {batch_size} does not split evenly over {self.world} processes")
        return batch_size // self.world


def from_env(device: str = "cpu") -> DistInfo:
    """Join the process group that ``torchrun`` set up (``WORLD_SIZE`` > 1), else a
    single-process :class:`DistInfo`. CUDA devices become ``cuda:LOCAL_RANK``."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return DistInfo(device=device)
    rank, local = int(os.environ["RANK"]), int(os.environ.get("LOCAL_RANK", "0"))
    if device.startswith("cuda"):
        device = f"cuda:{local}"
        torch.cuda.set_device(device)
    if not dist.is_initialized():
        dist.init_process_group("nccl" if device.startswith("cuda") else "gloo", rank=rank, world_size=world)
    return DistInfo(rank=rank, world=world, local_rank=local, device=device)


def wrap(model: torch.nn.Module, info: DistInfo) -> torch.nn.Module:
    """``model`` in :class:`~torch.nn.parallel.DistributedDataParallel` when the job has
    several processes (parameters broadcast from rank 0), else ``model`` itself."""
    if not info.active:
        return model
    from torch.nn.parallel import DistributedDataParallel

    ids = [torch.device(info.device).index] if info.device.startswith("cuda") else None
    return DistributedDataParallel(model, device_ids=ids, broadcast_buffers=False, find_unused_parameters=True)


def mean(value: float, info: DistInfo) -> float:
    """The mean of a scalar over all processes (the value itself when single-process)."""
    if not info.active:
        return value
    t = torch.tensor([value], dtype=torch.float64)
    dist.all_reduce(t)
    return float(t) / info.world


def check_in_sync(model: torch.nn.Module, info: DistInfo) -> None:
    """Raise when the processes' parameters differ (they must, under DDP, stay equal)."""
    if not info.active:
        return
    with torch.no_grad():
        total = torch.tensor([sum(float(p.double().sum()) for p in model.parameters())], dtype=torch.float64)
    gathered = [torch.zeros_like(total) for _ in range(info.world)]
    dist.all_gather(gathered, total)
    if any(not torch.allclose(g, gathered[0], rtol=1e-9, atol=0) for g in gathered):
        raise RuntimeError(f"data-parallel processes diverged: parameter sums {[float(g) for g in gathered]}")


def finish(info: DistInfo) -> None:
    if info.active and dist.is_initialized():
        dist.barrier()
        dist.destroy_process_group()
