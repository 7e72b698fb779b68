"""Distributed-training helpers shared by every SMooGPT trainer (plain DDP).

A trainer runs unchanged as one process or under `torchrun --nproc_per_node=N`:

    ctx = init_distributed("auto")           # reads RANK / WORLD_SIZE / LOCAL_RANK
    seed_everything(seed, ctx.rank)
    model = wrap_ddp(model.to(ctx.device), ctx)
    sampler = distributed_sampler(dataset, ctx, shuffle=True, seed=seed)
    ...
    if ctx.is_main: save_atomic(state, path)   # checkpoints and logs on rank 0 only
    shutdown(ctx)

The backend is gloo on CPU and nccl on CUDA. Ranks other than 0 log warnings only
(`quiet_non_main_ranks`), so one run prints one progress stream. Without the torchrun
environment variables everything degrades to a single process: no process group,
collectives become no-ops.
"""

from __future__ import annotations

import hashlib
import gc
import inspect
import logging
import os
import random
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import torch.distributed as dist
from torch import nn
from torch.utils.data import DistributedSampler, RandomSampler, SequentialSampler

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class DistContext:
    """Where this process sits in the job."""

    rank: int
    world_size: int
    local_rank: int
    device: torch.device
    backend: str | None  # None: single process, no process group

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    @property
    def distributed(self) -> bool:
        return self.backend is not None


def resolve_device(device: str | torch.device, local_rank: int = 0) -> torch.device:
    """'auto' → cuda:<local_rank> when CUDA is available, else cpu; anything else as given."""
    if str(device) == "auto":
        return torch.device(f"cuda:{local_rank}") if torch.cuda.is_available() else torch.device("cpu")
    device = torch.device(device)
    if device.type == "cuda" and device.index is None:
        device = torch.device(f"cuda:{local_rank}")
    return device


def init_distributed(device: str | torch.device = "auto") -> DistContext:
    """Join the torchrun process group if WORLD_SIZE > 1, else return a single-process context."""
    world_size = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    local_rank = int(os.environ.get("LOCAL_RANK", "0"))
    dev = resolve_device(device, local_rank)
    if world_size <= 1:
        return DistContext(0, 1, 0, dev, None)
    backend = "nccl" if dev.type == "cuda" else "gloo"
    if dev.type == "cuda":
        torch.cuda.set_device(dev)
    if not dist.is_initialized():
        dist.init_process_group(backend=backend, rank=rank, world_size=world_size)
    log.debug("rank %d/%d joined (%s, %s)", rank, world_size, backend, dev)
    return DistContext(rank, world_size, local_rank, dev, backend)


def shutdown(ctx: DistContext) -> None:
    """Leave the process group (after a final barrier so no rank exits early).

    The garbage collection first frees the DDP reducer and its finished gloo work objects
    while the interpreter is fully alive; left to interpreter shutdown, gloo's threads can
    release tensors after Python is gone and abort the process (seen once here as
    "terminate called without an active exception" on rank 1 at exit)."""
    if ctx.distributed and dist.is_initialized():
        gc.collect()
        dist.barrier()
        dist.destroy_process_group()
        gc.collect()


def barrier(ctx: DistContext) -> None:
    if ctx.distributed:
        dist.barrier()


class _WarningsOnly(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        return record.levelno >= logging.WARNING


def quiet_non_main_ranks(ctx: DistContext) -> None:
    """Make ranks other than 0 emit only warnings and errors (on the root logger handlers)."""
    if ctx.is_main:
        return
    root = logging.getLogger()
    for handler in root.handlers:
        handler.addFilter(_WarningsOnly())
    if not root.handlers:
        root.setLevel(logging.WARNING)


def seed_everything(seed: int, rank: int = 0) -> None:
    """Seed python, numpy and torch. Every rank gets the same torch seed, so models built
    after this start identical (DDP also broadcasts rank 0's weights); data sampling that
    must differ per rank should derive its own generator from (seed, rank)."""
    random.seed(seed + rank)
    np.random.seed((seed + rank) % 2**32)
    torch.manual_seed(seed)
    if torch.cuda.is_available():
        torch.cuda.manual_seed_all(seed)


def wrap_ddp(module: nn.Module, ctx: DistContext, sync_buffers_each_forward: bool = False
             ) -> nn.Module:
    """DistributedDataParallel around `module` when distributed, else `module` itself.

    Parameters and buffers are copied from rank 0 once, at wrapping. Buffers are not
    re-broadcast before each forward by default: modules that keep running state (EMA
    codebooks) keep it identical themselves by all-reducing their statistics."""
    if not ctx.distributed:
        return module
    device_ids = [ctx.device.index] if ctx.device.type == "cuda" else None
    kwargs = {}
    if "forward_sync_buffers" in inspect.signature(nn.parallel.DistributedDataParallel).parameters:
        kwargs["forward_sync_buffers"] = sync_buffers_each_forward
    else:  # torch releases before forward_sync_buffers
        kwargs["broadcast_buffers"] = sync_buffers_each_forward
    return nn.parallel.DistributedDataParallel(module, device_ids=device_ids, **kwargs)


def unwrap(module: nn.Module) -> nn.Module:
    """The plain module inside a DDP wrapper (or the module itself)."""
    return module.module if isinstance(module, nn.parallel.DistributedDataParallel) else module


def distributed_sampler(dataset, ctx: DistContext, shuffle: bool = True, seed: int = 0,
                        drop_last: bool = False):
    """A DistributedSampler that gives each rank its own shard when distributed, else a
    (seeded) random or sequential sampler. Call `sampler.set_epoch(e)` each epoch when it
    has that method."""
    if ctx.distributed:
        return DistributedSampler(dataset, num_replicas=ctx.world_size, rank=ctx.rank,
                                  shuffle=shuffle, seed=seed, drop_last=drop_last)
    if shuffle:
        return RandomSampler(dataset, generator=torch.Generator().manual_seed(seed))
    return SequentialSampler(dataset)


def all_reduce_mean(value: torch.Tensor, ctx: DistContext) -> torch.Tensor:
    """Mean of a tensor over ranks (a copy; the input is unchanged)."""
    out = value.detach().clone()
    if ctx.distributed:
        dist.all_reduce(out)
        out /= ctx.world_size
    return out


def state_digest(module: nn.Module) -> str:
    """SHA-256 over a module's parameters and buffers (names, dtypes and bytes)."""
    h = hashlib.sha256()
    for name, tensor in sorted(unwrap(module).state_dict().items()):
        t = tensor.detach().cpu().contiguous()
        h.update(name.encode())
        h.update(str(t.dtype).encode())
        h.update(t.reshape(-1).view(torch.uint8).numpy().tobytes() if t.numel() else b"")
    return h.hexdigest()


def gather_digests(module: nn.Module, ctx: DistContext) -> list[str]:
    """Every rank's `state_digest` (rank order); equal entries mean identical replicas."""
    digest = state_digest(module)
    if not ctx.distributed:
        return [digest]
    out: list = [None] * ctx.world_size
    dist.all_gather_object(out, digest)
    return out


def save_atomic(obj, path: str | Path) -> Path:
    """torch.save to a temporary file, then rename: a crash never leaves a torn checkpoint."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)
    return path
