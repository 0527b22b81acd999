"""Data-parallel training: one run split over W processes (`torchrun`, or `grasp-bench train
--data-parallel W`, which starts them itself: `launch`).

Each batch of B objects is cut into S equal shards (S = the world size W unless `--shards S`
says otherwise; W must divide S and S must divide B). Shard k holds objects k*B/S .. (k+1)*B/S - 1
of the batch the single-process loader gives, so every rank follows the same batch order, and its
loss draws its random numbers (time samples, prior noise) from a stream of its own, seeded by
(seed, step, k) (`shard_rng`). Rank r computes shards r*S/W .. (r+1)*S/W - 1; the gradients are
summed over the ranks and divided by S, and every rank applies the same Adam step. One process
taking the S shards in turn (`--shards S`) therefore does the same maths as S processes, and
gives the same losses and weights. With one shard nothing of this runs: the plain run.

The world comes from torchrun's environment (WORLD_SIZE, RANK, LOCAL_RANK): gloo on the CPU,
nccl on CUDA with rank r on cuda:LOCAL_RANK. Only rank 0 (`is_main`) writes files.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import multiprocessing.connection
import os
import signal
import socket
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import torch
import torch.distributed as dist
from torch import Tensor, nn

from grasp_bench.bench.core.errors import GraspBenchError

__all__ = ["world_size", "rank", "local_rank", "is_main", "check_layout", "Sharding", "sharding",
           "ShardedBatch", "shard_batches", "shard_seed", "shard_rng", "backend", "process_group",
           "sharded_backward", "mean_loss", "average_gradients", "agreed", "barrier", "launch"]  # fmt: skip


def world_size() -> int:
    """Processes of this run (torchrun's WORLD_SIZE; 1 without it)."""
    return int(os.environ.get("WORLD_SIZE", "1"))


def rank() -> int:
    """This process's rank (torchrun's RANK; 0 without it)."""
    return int(os.environ.get("RANK", "0"))


def local_rank() -> int:
    """This process's rank on its machine (torchrun's LOCAL_RANK), the CUDA device it uses."""
    return int(os.environ.get("LOCAL_RANK", "0"))


def is_main() -> bool:
    """Whether this process writes the run's files (rank 0; the only process of a plain run)."""
    return rank() == 0


def check_layout(objects_per_batch: int, shards: int, world: int) -> None:
    """Raise `GraspBenchError` unless `world` divides `shards` and `shards` divides the batch."""
    if world < 1 or shards < 1:
        raise GraspBenchError(f"the world size and --shards must be >= 1, got {world} and {shards}")
    if shards % world:
        raise GraspBenchError(f"--shards {shards} is not a multiple of the world size {world}")
    if objects_per_batch % shards:
        by = f"the world size {shards}" if shards == world else f"--shards {shards}"
        raise GraspBenchError(f"--objects-per-batch {objects_per_batch} is not divisible by {by}")


@dataclass(frozen=True)
class Sharding:
    """How a run cuts its batches: `count` shards, `world` processes, this one of `rank`."""

    count: int
    world: int
    rank: int
    seed: int

    @property
    def local(self) -> range:
        """The shards this process computes."""
        per = self.count // self.world
        return range(self.rank * per, (self.rank + 1) * per)

    def batches_per_epoch(self, objects: int, objects_per_batch: int) -> int:
        """Full batches in an epoch (a smaller last batch does not cut into equal shards)."""
        if objects < objects_per_batch:
            raise GraspBenchError(f"the train split has {objects} objects, fewer than one batch of "
                                  f"{objects_per_batch} to cut into {self.count} shards")  # fmt: skip
        return objects // objects_per_batch


def sharding(shards: int | None, objects_per_batch: int, seed: int) -> Sharding | None:
    """This process's `Sharding` (`shards` None: one per process), or None for the plain run.

    Raises:
        GraspBenchError: the layout does not divide (`check_layout`).
    """
    world = world_size()
    count = world if shards is None else shards
    check_layout(objects_per_batch, count, world)
    return None if count == 1 else Sharding(count, world, rank(), seed)


@dataclass(frozen=True)
class ShardedBatch:
    """One batch as this process computes it: (shard index, that shard's batch) pairs."""

    parts: list[tuple[int, dict[str, Any]]]
    sharding: Sharding

    def map(self, fn: Callable[[dict[str, Any]], dict[str, Any]]) -> ShardedBatch:
        return replace(self, parts=[(k, fn(part)) for k, part in self.parts])


class _Indices(torch.utils.data.Dataset):
    """A dataset's item indices, which `make_loader` orders exactly as it orders the dataset."""

    def __init__(self, dataset: Any) -> None:
        self.n, self.seed, self.epoch = len(dataset), dataset.seed, dataset.epoch

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, i: int) -> int:
        return i


def shard_batches(dataset: Any, objects_per_batch: int, sharding: Sharding) -> Iterator[ShardedBatch]:
    """The current epoch's full batches in `make_loader`'s order, as this process's shards (only
    their objects are loaded)."""
    from torch.utils.data import default_collate

    from grasp_bench.bench.data.torch_dataset import make_loader

    size = objects_per_batch // sharding.count
    for indices in make_loader(_Indices(dataset), batch_size=objects_per_batch):
        if len(indices) < objects_per_batch:
            return
        ids = indices.tolist()
        yield ShardedBatch([(k, default_collate([dataset[j] for j in ids[k * size:(k + 1) * size]]))
                            for k in sharding.local], sharding)  # fmt: skip


def shard_seed(seed: int, step: int, shard: int) -> int:
    """The seed of shard `shard`'s random draws at step `step`."""
    return int(np.random.SeedSequence([seed, step, shard]).generate_state(1, dtype=np.uint64)[0])


@contextlib.contextmanager
def shard_rng(seed: int, step: int, shard: int, device: torch.device) -> Iterator[None]:
    """Run the block on torch's generators (CPU, and `device` if CUDA) seeded for (seed, step,
    shard); their states before the block come back after it."""
    cuda = device.type == "cuda"
    with torch.random.fork_rng(devices=[device] if cuda else []):
        value = shard_seed(seed, step, shard)
        torch.default_generator.manual_seed(value)
        if cuda:
            with torch.cuda.device(device):
                torch.cuda.manual_seed(value)
        yield


def backend(device: str) -> str:
    """The process-group backend for `device`: gloo on the CPU, nccl on CUDA.

    Raises:
        GraspBenchError: CUDA asked for where torch has no CUDA (or no nccl).
    """
    kind = torch.device(device).type
    if kind == "cpu":
        return "gloo"
    if kind != "cuda":
        raise GraspBenchError(f"data-parallel training runs on cpu (gloo) or cuda (nccl), not {device}")
    if not (torch.cuda.is_available() and dist.is_nccl_available()):
        build = f"CUDA {torch.version.cuda}" if torch.version.cuda else "a CPU-only build"
        raise GraspBenchError(f"--device {device} trains data-parallel over nccl, which torch {torch.__version__} "
                              f"({build}) cannot use without a CUDA device; use --device cpu (gloo)")  # fmt: skip
    return "nccl"


@contextlib.contextmanager
def process_group(device: str) -> Iterator[torch.device]:
    """The block within this run's process group (opened here unless one is open already), given
    the device this rank trains on: `device` itself in a plain run, cuda:LOCAL_RANK on CUDA."""
    if world_size() == 1:
        yield torch.device(device)
        return
    name = backend(device)
    dev = torch.device("cpu")
    if name == "nccl":
        if local_rank() >= torch.cuda.device_count():
            raise GraspBenchError(f"rank {rank()} wants cuda:{local_rank()}, and torch sees "
                                  f"{torch.cuda.device_count()} CUDA device(s) on this machine")  # fmt: skip
        dev = torch.device("cuda", local_rank())
        torch.cuda.set_device(dev)
    opened = not dist.is_initialized()
    if opened:
        dist.init_process_group(name, device_id=dev if name == "nccl" else None)
    try:
        yield dev
    finally:
        if opened:
            dist.destroy_process_group()


def sharded_backward(net: nn.Module, batch: ShardedBatch, step: int,
                     loss: Callable[[dict[str, Any]], tuple[Tensor, dict[str, float]]],
                     clock: Any) -> tuple[Tensor, dict[str, float]]:
    """Each of this process's shards in turn: `loss(part)` (its total and log) on the shard's own
    random stream, then its backward. Returns the mean loss over all shards and, where that is
    finite (on every rank alike), leaves the mean gradient in the parameters and returns the
    mean log (else this process's last log)."""
    device, seed = next(net.parameters()).device, batch.sharding.seed
    totals, logs = [], []
    for index, part in batch.parts:
        with clock.phase("loss (rest)"), shard_rng(seed, step, index, device):
            total, log = loss(part)
        with clock.phase("backward"):
            if torch.isfinite(total):
                total.backward()
        totals.append(float(total.detach()))
        logs.append(log)
    with clock.phase("backward"):
        total = mean_loss(totals, batch.sharding)
        if not torch.isfinite(total):
            return total, logs[-1]
        return total, average_gradients(net, logs, batch.sharding)


def mean_loss(losses: list[float], sharding: Sharding) -> Tensor:
    """The mean loss over all shards of a batch, given this process's shards' losses."""
    total = torch.tensor([sum(losses)], dtype=torch.float64, device=_collective_device())
    if sharding.world > 1:
        dist.all_reduce(total)
    return total[0].cpu() / sharding.count


def average_gradients(net: nn.Module, logs: list[dict[str, float]], sharding: Sharding) -> dict[str, float]:
    """Turn each parameter's gradient, summed over this process's shards, into its mean over all
    shards (the same on every rank; None where no shard gave one); returns the mean of the logs."""
    params, keys = list(net.parameters()), list(logs[0])
    grads = [torch.zeros_like(p) if p.grad is None else p.grad for p in params]
    flags = [float(p.grad is not None) for p in params]
    log_sums = [sum(float(log[k]) for log in logs) for k in keys]
    flat = torch.cat([g.reshape(-1) for g in grads] + [grads[0].new_tensor(flags + log_sums)])
    if sharding.world > 1:
        dist.all_reduce(flat)  # one collective: the gradients, which have them, and the logs
    flat /= sharding.count
    n = len(flat) - len(params) - len(keys)
    offset = 0
    for p, flag in zip(params, flat[n:n + len(params)].tolist()):
        p.grad = flat[offset:offset + p.numel()].view_as(p) if flag > 0 else None
        offset += p.numel()
    return dict(zip(keys, flat[n + len(params):].tolist()))


def _collective_device() -> torch.device:
    """Where this process's collectives keep their tensors (nccl: its CUDA device)."""
    if dist.is_initialized() and dist.get_backend() == "nccl":
        return torch.device("cuda", torch.cuda.current_device())
    return torch.device("cpu")


def agreed(value: float) -> float:
    """Rank 0's `value` on every rank (e.g. its clock, so that all stop at the same step)."""
    if world_size() == 1 or not dist.is_initialized():
        return value
    out = torch.tensor([value], dtype=torch.float64, device=_collective_device())
    dist.broadcast(out, src=0)
    return float(out[0])


def barrier() -> None:
    """Wait until every rank is here (nothing in a plain run)."""
    if world_size() > 1 and dist.is_initialized():
        dist.barrier()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _rank_main(fn: Callable[..., Any], args: tuple[Any, ...], env: dict[str, str], errors: Any) -> None:
    """A rank started by `launch`: torchrun's environment, then `fn(*args)`."""
    from grasp_bench.bench.runner.interrupts import sigterm_as_interrupt

    os.environ.update(env)
    try:
        with sigterm_as_interrupt():
            _stop_with_launcher()
            fn(*args)
    except GraspBenchError as exc:
        errors.send(str(exc))
        sys.exit(2)
    except KeyboardInterrupt:
        sys.exit(130)


def _stop_with_launcher() -> None:
    """Have a SIGTERM sent to this rank when `launch`'s process ends, however it ends (a rank
    left behind would train on, unseen, holding no lock)."""
    from grasp_bench.sim.pool import exit_with_parent

    parent = multiprocessing.parent_process()
    if parent is not None:
        exit_with_parent(parent.pid, on_orphan=lambda: os.kill(os.getpid(), signal.SIGTERM))


def _stop(procs: list[Any], signum: int, wait: float) -> None:
    """Send `signum` to the ranks still running, give them `wait` s to stop, then kill them."""
    for p in procs:
        if p.is_alive():
            os.kill(p.pid, signum)
    for p in procs:
        p.join(wait)
        if p.is_alive():
            p.kill()
            p.join()


def launch(fn: Callable[..., Any], args: tuple[Any, ...], world: int) -> None:
    """Run `fn(*args)` in `world` new processes on this machine, ranks 0 .. world-1 of one run
    (with the environment torchrun would give them); return when all have finished.

    Raises:
        GraspBenchError: the first one-line error a rank raised, or a rank that failed.
        KeyboardInterrupt: Ctrl-C or SIGTERM, after the ranks stopped (rank 0 saves the state).
    """
    ctx = torch.multiprocessing.get_context("spawn")
    pipes = [ctx.Pipe(duplex=False) for _ in range(world)]  # (read, write): a rank's one-line error
    env = {"MASTER_ADDR": "127.0.0.1", "MASTER_PORT": str(_free_port()), "WORLD_SIZE": str(world),
           "LOCAL_WORLD_SIZE": str(world)}  # fmt: skip
    ranks = [{**env, "RANK": str(r), "LOCAL_RANK": str(r)} for r in range(world)]
    procs = [ctx.Process(target=_rank_main, args=(fn, args, ranks[r], pipes[r][1])) for r in range(world)]
    for p in procs:
        p.start()
    try:
        running = list(procs)
        while running:
            multiprocessing.connection.wait([p.sentinel for p in running])
            running = [p for p in running if p.exitcode is None]
            failed = next((p for p in procs if p.exitcode not in (None, 0)), None)
            if failed is not None:  # the others would wait for it in their next collective
                _stop(procs, signal.SIGTERM, 10.0)
                first = procs.index(failed)
                for read, _ in pipes[first:] + pipes[:first]:  # the failed rank's own line first
                    if read.poll():
                        raise GraspBenchError(read.recv())
                raise GraspBenchError(f"rank {first} of {world} failed (exit status "
                                      f"{failed.exitcode}); see its output above")  # fmt: skip
    except KeyboardInterrupt as exc:
        # Ctrl-C reaches every process of the terminal's group; a signal sent to this process
        # alone (kill, a scheduler) is passed on.
        signum = getattr(exc, "signum", signal.SIGINT)
        if signum == signal.SIGINT:
            for p in procs:
                p.join(5.0)
        _stop(procs, signum, 60.0)
        raise
