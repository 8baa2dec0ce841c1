"""torch.distributed helpers for the trainer: detect torchrun, set up the process group, reduce.

``torchrun --nproc_per_node=N script.py`` sets ``RANK``, ``LOCAL_RANK`` and ``WORLD_SIZE``; they
are read when :func:`setup` is called, never at import. The backend is gloo on CPU and nccl on
CUDA (each rank then uses ``cuda:LOCAL_RANK``). Without those variables (or with a world of one)
every helper here is a no-op, so the same trainer code runs on one process.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import torch
import torch.distributed as dist


@dataclass(frozen=True)
class Distributed:
    """Where this process stands in the job: its rank, the world size and its device."""

    rank: int
    world_size: int
    device: torch.device
    owns_group: bool  # True when setup() created the process group (teardown destroys it)

    @property
    def is_main(self) -> bool:
        """True on the process that writes logs, checkpoints and weights (rank 0)."""
        return self.rank == 0

    @property
    def active(self) -> bool:
        """True when more than one process takes part."""
        return self.world_size > 1


def launched_world_size() -> int:
    """World size set by torchrun in the environment (1 when not launched by it)."""
    return int(os.environ.get("WORLD_SIZE", "1"))


def setup(device: str) -> Distributed:
    """Join the torchrun job if there is one (creating the process group) and pick the device."""
    world_size = launched_world_size()
    wants_cuda = torch.device(device).type == "cuda"
    if wants_cuda and not torch.cuda.is_available():
        raise ValueError(
            f"trainer.device={device!r} but CUDA is not available here: use trainer.device=cpu"
        )
    if world_size <= 1:
        return Distributed(0, 1, torch.device(device), owns_group=False)
    local_rank = int(os.environ.get("LOCAL_RANK", "0"))
    rank_device = torch.device("cuda", local_rank) if wants_cuda else torch.device(device)
    if wants_cuda:
        torch.cuda.set_device(rank_device)
    owns_group = not dist.is_initialized()
    if owns_group:
        dist.init_process_group(backend="nccl" if wants_cuda else "gloo")
    return Distributed(dist.get_rank(), dist.get_world_size(), rank_device, owns_group)


def teardown(ctx: Distributed) -> None:
    """Destroy the process group if :func:`setup` created it (leave a caller's group alone)."""
    if ctx.owns_group and dist.is_initialized():
        dist.destroy_process_group()


def all_reduce_sum(ctx: Distributed, tensor: torch.Tensor) -> torch.Tensor:
    """Sum ``tensor`` over all ranks in place (returned for chaining); no-op on one process."""
    if ctx.active:
        dist.all_reduce(tensor, op=dist.ReduceOp.SUM)
    return tensor


def barrier(ctx: Distributed) -> None:
    """Wait until every rank gets here; no-op on one process."""
    if ctx.active:
        dist.barrier()


def broadcast_from_main(ctx: Distributed, value: object) -> object:
    """Send a picklable value from rank 0 to every rank; returns it on all of them."""
    if not ctx.active:
        return value
    box = [value]
    dist.broadcast_object_list(box, src=0)
    return box[0]
