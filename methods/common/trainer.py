"""The one training loop of every learned method: Adam on a method's loss, resumable and exact.

A method supplies its network builder and its loss (see `TrainingRun`); this module does the
rest. Every `save_every` steps the full training state (weights, optimizer, torch RNG, step,
time spent) is written atomically next to the checkpoint as `<name>.state.pt`; a rerun with the
same settings continues from it and ends with the same weights as an uninterrupted run. Item i
of epoch e of the dataset, and the batch order of an epoch, are functions of (seed, e, i) only,
so resuming skips the batches an epoch already consumed. A non-finite loss or gradient stops
training with a `NonFiniteLossError` before the bad update, writing the state as of the start
of that step (the last good state). With `validate_every`, a method's validation metrics are
appended to `<name>.validation.csv` beside the checkpoint every K steps and at the end.
Under torchrun (or with `TrainOptions.shards`) each batch is cut into shards with random streams
of their own and the gradients are averaged over them (`methods.common.distributed`); rank 0
writes the files.
"""

from __future__ import annotations

import contextlib
import csv
import io
import math
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, Protocol

import torch
from torch import Tensor, nn

from grasp_bench.bench.core.atomic import atomic_path, remove_stale_files
from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.core.interface import TrainOptions
from grasp_bench.bench.core.numerics import numerics_key
from grasp_bench.bench.core.observation import OBSERVATIONS
from grasp_bench.bench.core.threads import pinned_threads
from grasp_bench.methods.common import distributed
from grasp_bench.methods.common.checkpoint import save_checkpoint, save_torch_file
from grasp_bench.methods.common.distributed import ShardedBatch
from grasp_bench.methods.common.train_state import load_state, state_path

__all__ = [
    "TrainConfig",
    "TrainingRun",
    "LossFn",
    "NonFiniteLossError",
    "train",
    "training_step",
    "state_path",
    "validation_path",
    "kept_checkpoint_path",
    "check_keep_steps",
]


@dataclass(frozen=True)
class TrainConfig:
    """Optimisation settings shared by every method: the same budget for all (10 000 steps, about
    30 minutes for GraspMF on one core of this project's 2-core machines); `TrainOptions`
    overrides them per run.

    Attributes:
        steps: Adam steps.
        objects_per_batch: objects per batch (the GraspMF paper: 2).
        grasps_per_object: successful grasps per object per batch (the paper: 200).
        cloud_points: points per training cloud.
        sdf_points: SDF samples per object.
        lr: Adam learning rate (the GraspMF paper: 1e-4, constant, over ~10K GPU epochs; 1e-3
            with warm-up and cosine decay fits the CPU budget and trains stably, docs/training.md).
        warmup_fraction: share of `steps` over which the learning rate ramps up linearly to lr.
        lr_schedule: "constant", or "cosine" (decay to 0 at `steps` after the warm-up).
        grad_clip: clip the global gradient norm to this value (None: no clipping).
        save_every: steps between saves of the resumable state.
        threads: torch intra-op threads while training (restored afterwards).
        validate_every: steps between validation rows (0: no validation).
        budget_minutes: stop after this much training time, counted across resumes (None: no
            limit); the checkpoint records the step reached.
        observation: what each item shows the network, as `--observation` names it. "partial"
            trains on single views (the GraspMF paper's partial-observation protocol): each
            object's cloud is a fresh single view, drawn per step, and its target grasps are the
            positives that view observed. "full" (the shipped recipe): the surface cloud. Left
            out of `identity` while "full", so the full-cloud runs keep the identity (and
            resumable state) they had before it existed.
    """

    steps: int = 10_000
    objects_per_batch: int = 2
    grasps_per_object: int = 128
    cloud_points: int = 1024
    sdf_points: int = 512
    lr: float = 1e-3
    warmup_fraction: float = 0.05
    lr_schedule: str = "cosine"
    grad_clip: float | None = None
    save_every: int = 100
    threads: int = 1
    validate_every: int = 0
    budget_minutes: float | None = None
    observation: str = "full"

    def __post_init__(self) -> None:
        for name in ("steps", "objects_per_batch", "grasps_per_object", "cloud_points", "sdf_points",
                     "save_every", "threads"):  # fmt: skip
            if getattr(self, name) < 1:
                raise GraspBenchError(f"training setting {name} must be >= 1, got {getattr(self, name)}")
        if not self.lr > 0 or self.validate_every < 0 or not 0 <= self.warmup_fraction < 1:
            raise GraspBenchError("the learning rate must be > 0, validate_every >= 0 and the warm-up "
                                  "fraction in [0, 1)")
        if self.lr_schedule not in LR_SCHEDULES:
            raise GraspBenchError(f"lr_schedule must be one of {LR_SCHEDULES}, got {self.lr_schedule!r}")
        if self.grad_clip is not None and not self.grad_clip > 0:
            raise GraspBenchError(f"grad_clip must be > 0 (or None), got {self.grad_clip}")
        if self.budget_minutes is not None and not self.budget_minutes > 0:
            raise GraspBenchError(f"the budget must be > 0 minutes, got {self.budget_minutes}")
        if self.observation not in OBSERVATIONS:
            raise GraspBenchError(f"observation must be one of {', '.join(OBSERVATIONS)}, got {self.observation!r}")

    def with_options(self, options: TrainOptions) -> TrainConfig:
        """This config with every override `options` sets (fields left None keep their value)."""
        names = ("steps", "lr", "objects_per_batch", "grasps_per_object", "threads", "budget_minutes",
                 "validate_every", "observation")  # fmt: skip
        return replace(self, **{k: getattr(options, k) for k in names if getattr(options, k) is not None})

    def lr_at(self, step: int) -> float:
        """The learning rate of optimisation step `step` (0-based)."""
        warmup = round(self.warmup_fraction * self.steps)
        factor = min(1.0, (step + 1) / warmup) if warmup else 1.0
        if self.lr_schedule == "cosine":
            progress = max(0, step - warmup) / max(1, self.steps - warmup)
            factor *= 0.5 * (1.0 + math.cos(math.pi * min(1.0, progress)))
        return self.lr * factor

    def identity(self) -> dict[str, Any]:
        """The settings that change the weights (validation and the time budget do not)."""
        out = asdict(self)
        del out["validate_every"], out["budget_minutes"]
        if self.observation == "full":
            del out["observation"]
        return out


class LossFn(Protocol):
    """`loss(net, batch, step, total_steps)`: a scalar tensor, or an object with `total` (the
    scalar) and `log() -> dict[str, float]` (shown on the progress bar)."""

    def __call__(self, net: nn.Module, batch: dict[str, Any], step: int, total_steps: int) -> Any: ...


@dataclass(frozen=True)
class TrainingRun:
    """What one method contributes to a training run.

    Attributes:
        method: registered method name (stored in the checkpoint).
        config: the method's config (`to_dict()`); part of the resume identity.
        build_network: builds the untrained network (called after seeding torch).
        build_loss: builds the loss (called after the network).
        validate: optional `validate(net) -> {metric: value}`, run every `validate_every`
            steps in eval mode, without gradients and on a forked RNG (so it never changes
            the weights).
    """

    method: str
    config: Any
    build_network: Callable[[], nn.Module]
    build_loss: Callable[[], LossFn]
    validate: Callable[[nn.Module], dict[str, float]] | None = None


class NonFiniteLossError(GraspBenchError):
    """Training met a NaN or infinite loss or gradient and stopped before applying it."""


def kept_checkpoint_path(checkpoint: Path, step: int) -> Path:
    """Where the copy of `checkpoint` kept at `step` goes: `steps/STEP/NAME.pt` beside it, one
    folder per step, so that `sweep --checkpoints DIR/steps/STEP` sweeps every method kept there."""
    checkpoint = Path(checkpoint)
    return checkpoint.parent / "steps" / str(step) / checkpoint.name


def check_keep_steps(keep_steps: tuple[int, ...], steps: int) -> None:
    """Refuse, in one line, a kept-checkpoint list that is not increasing, holds a step < 1 or
    one beyond the run's `steps`."""
    if any(b <= a for a, b in zip(keep_steps, keep_steps[1:])):
        raise GraspBenchError(f"--keep-steps must be increasing, got {','.join(map(str, keep_steps))}")
    if keep_steps and (keep_steps[0] < 1 or keep_steps[-1] > steps):
        raise GraspBenchError(f"--keep-steps must lie in 1..{steps} (the run's --steps), got "
                              f"{','.join(map(str, keep_steps))}")


def validation_path(checkpoint: Path) -> Path:
    """The validation CSV written beside `checkpoint`."""
    return Path(checkpoint).with_suffix(".validation.csv")


LR_SCHEDULES = ("constant", "cosine")
def _total_and_log(out: Any) -> tuple[Tensor, dict[str, float]]:
    if isinstance(out, Tensor):
        return out, {"loss": float(out.detach())}
    return out.total, out.log()


def _to_device(batch: Any, device: torch.device) -> Any:
    """The batch with its tensors on `device` (other entries, e.g. object ids, as they are)."""
    if isinstance(batch, ShardedBatch):
        return batch.map(lambda part: _to_device(part, device))
    if device.type == "cpu":
        return batch
    return {k: v.to(device, non_blocking=True) if isinstance(v, Tensor) else v for k, v in batch.items()}


def _grad_norm(net: nn.Module) -> Tensor:
    grads = [p.grad.detach() for p in net.parameters() if p.grad is not None]
    if not grads:
        return torch.zeros(())
    return torch.linalg.vector_norm(torch.stack([torch.linalg.vector_norm(g) for g in grads]))


class _NoClock:
    """Stands in for a `PhaseClock` when a step is not being timed."""

    @contextlib.contextmanager
    def phase(self, name: str) -> Iterator[None]:
        yield


def _loss(loss_fn: LossFn, net: nn.Module, batch: dict[str, Any], step: int, total_steps: int,
          method: str) -> tuple[Tensor, dict[str, float]]:
    try:
        return _total_and_log(loss_fn(net, batch, step, total_steps))
    except torch.linalg.LinAlgError as exc:  # e.g. an SVD of non-finite network outputs
        print(f"{method}: {str(exc).splitlines()[0]}", file=sys.stderr)
        return torch.tensor(math.nan), {"linalg_error": math.nan}


def training_step(net: nn.Module, optimizer: torch.optim.Optimizer, loss_fn: LossFn, batch: Any,
                  step: int, config: TrainConfig, method: str = "", before_update: Callable[[], None] | None = None,
                  clock: Any = None) -> tuple[float, dict[str, float]]:
    """One optimisation step, as `train` runs it: loss, backward, finite check, clip, Adam update.

    Args:
        batch: a batch of `make_loader`, or a `ShardedBatch` (the mean over its shards, with the
            other ranks'; `methods.common.distributed`).
        step: the step's 0-based index (the loss's schedules and the learning rate read it).
        before_update: called just before the parameters change (the trainer marks its state
            as half-applied there).
        clock: a `PhaseClock` (`bench.runner.phase_clock`) that times the phases; None: untimed.
    Returns:
        The loss value and the loss's log.
    Raises:
        NonFiniteLossError: the loss or a gradient is NaN or infinite (nothing was updated).
    """
    clock = clock or _NoClock()
    if isinstance(batch, ShardedBatch):
        optimizer.zero_grad(set_to_none=True)
        total, log = distributed.sharded_backward(
            net, batch, step, lambda part: _loss(loss_fn, net, part, step, config.steps, method), clock)
    else:
        with clock.phase("loss (rest)"):
            total, log = _loss(loss_fn, net, batch, step, config.steps, method)
        with clock.phase("backward"):
            optimizer.zero_grad(set_to_none=True)
            if torch.isfinite(total):
                total.backward()
    with clock.phase("check"):
        if not (torch.isfinite(total) and torch.isfinite(_grad_norm(net))):
            terms = ", ".join(f"{k}={v:.4g}" for k, v in log.items())
            raise NonFiniteLossError(f"{method}: non-finite loss or gradient at step {step + 1} ({terms})")
    with clock.phase("optimiser"):
        if config.grad_clip is not None:
            nn.utils.clip_grad_norm_(net.parameters(), config.grad_clip)
        for group in optimizer.param_groups:
            group["lr"] = config.lr_at(step)
        if before_update is not None:
            before_update()
        optimizer.step()
    return float(total.detach()), log


class _ValidationLog:
    """Rows of `<checkpoint>.validation.csv`; rows past a resumed step are dropped."""

    def __init__(self, path: Path, resumed_step: int, fresh: bool) -> None:
        self.path, self.rows = path, []
        if not fresh and path.is_file():
            with open(path, newline="") as f:
                self.rows = [r for r in csv.DictReader(f) if int(r["step"]) <= resumed_step]

    def add(self, row: dict[str, float]) -> None:
        self.rows.append(row)
        columns = list(dict.fromkeys(k for r in self.rows for k in r))
        text = io.StringIO()
        writer = csv.DictWriter(text, fieldnames=columns)
        writer.writeheader()
        writer.writerows(self.rows)
        with atomic_path(self.path) as tmp:
            tmp.write_text(text.getvalue())


def train(run: TrainingRun, config: TrainConfig, options: TrainOptions) -> Path:
    """Train `run` on the dataset's `train` split and write its checkpoint to `options.out`.

    Raises:
        GraspBenchError: the dataset has no trainable object, or the saved state belongs to
            another run.
        NonFiniteLossError: a NaN or infinite loss or gradient (the last good state is kept).
    """
    from grasp_bench.bench.data.torch_dataset import GraspDataset, make_loader

    config = config.with_options(options)
    check_keep_steps(tuple(options.keep_steps), config.steps)
    out = Path(options.out)
    sharding = distributed.sharding(options.shards, config.objects_per_batch, options.seed)
    with pinned_threads(config.threads), distributed.process_group(options.device) as device:
        dataset = GraspDataset(options.data, "train", n_grasps=config.grasps_per_object,
                               n_points=config.cloud_points, n_sdf=config.sdf_points, rotate=True,
                               observation=config.observation, seed=options.seed)  # fmt: skip
        if len(dataset) == 0:
            raise GraspBenchError("the train split has no object with a successful grasp")
        # The kernels decide the bits of every step: a state resumes only under the ones it was made
        # with (`pinned-1` on any x86-64 CPU, else this CPU's own choice).
        identity = {"method": run.method, "config": run.config.to_dict(), "train": config.identity(),
                    "seed": options.seed, "manifest": dataset.manifest_hash, "kernels": numerics_key()}  # fmt: skip
        if sharding is not None:  # another run than the plain one (whose identity stays as it was)
            identity["data_parallel"] = sharding.count
        torch.manual_seed(options.seed)
        net = run.build_network().to(device)  # initial weights drawn on the CPU: the same everywhere
        optimizer = torch.optim.Adam(net.parameters(), lr=config.lr)
        loss_fn = run.build_loss()
        step, seconds = 0, 0.0
        state_file = state_path(out)
        state_file.parent.mkdir(parents=True, exist_ok=True)
        if distributed.is_main():
            remove_stale_files(state_file.parent)  # the partial state of a run killed mid-save
        if options.resume and state_file.is_file():
            state = load_state(state_file, identity, options.across_kernels)
            net.load_state_dict(state["weights"])
            optimizer.load_state_dict(state["optimizer"])
            torch.set_rng_state(state["rng"])
            step, seconds = int(state["step"]), float(state["train_seconds"])
        validation = _ValidationLog(validation_path(out), step, fresh=not options.resume)
        record = {**identity, "processes": distributed.world_size()}  # what a checkpoint says of its run

        def save_state(rng: Tensor) -> None:
            if not distributed.is_main():
                return
            save_torch_file(state_file, {
                "identity": identity, "weights": net.state_dict(), "optimizer": optimizer.state_dict(),
                "rng": rng, "step": step, "train_seconds": seconds,
            })  # fmt: skip

        def keep(at: int) -> None:
            """The checkpoint of step `at` (the weights now), written once."""
            path = kept_checkpoint_path(out, at)
            if distributed.is_main() and not path.is_file():
                path.parent.mkdir(parents=True, exist_ok=True)
                save_checkpoint(path, method=run.method, config=run.config, net=net,
                                manifest_hash=dataset.manifest_hash, step=at, train_seconds=seconds,
                                training=record)  # fmt: skip

        if step in options.keep_steps:  # a run stopped right after such a step, before keeping it
            keep(step)

        def validate() -> None:
            if not distributed.is_main():
                return
            net.eval()
            with torch.random.fork_rng(), torch.no_grad():
                metrics = run.validate(net)
            net.train()
            validation.add({"step": step, "train_seconds": round(seconds, 3), **metrics})

        budget = math.inf if config.budget_minutes is None else 60.0 * config.budget_minutes
        batches_per_epoch = (-(-len(dataset) // config.objects_per_batch) if sharding is None
                             else sharding.batches_per_epoch(len(dataset), config.objects_per_batch))
        bar = None
        if options.progress and distributed.is_main():
            from tqdm import tqdm

            bar = tqdm(total=config.steps, initial=step, unit="step", desc=f"train {run.method}")
        if run.validate is not None and config.validate_every and step == 0:
            validate()  # where the curve starts: the untrained network
        net.train()
        started = time.perf_counter() - seconds
        safe_rng: Tensor | None = torch.get_rng_state()  # None while an update is half-applied

        def before_update() -> None:
            nonlocal safe_rng
            safe_rng = None  # from here until the step is counted

        try:
            while step < config.steps and seconds < budget:
                epoch, skip = divmod(step, batches_per_epoch)
                dataset.set_epoch(epoch)
                batches = (make_loader(dataset, batch_size=config.objects_per_batch) if sharding is None
                           else distributed.shard_batches(dataset, config.objects_per_batch, sharding))
                for i, batch in enumerate(batches):
                    if i < skip:
                        continue
                    batch = _to_device(batch, device)
                    rng_at_start = torch.get_rng_state()
                    try:
                        _, log = training_step(net, optimizer, loss_fn, batch, step, config, method=run.method,
                                               before_update=before_update)  # fmt: skip
                    except NonFiniteLossError as exc:
                        save_state(rng_at_start)
                        raise NonFiniteLossError(f"{exc}; training stopped before that update, the last good "
                                                 f"state (step {step}) is in {state_file}") from None
                    step += 1
                    seconds = time.perf_counter() - started
                    if budget < math.inf:  # every rank stops at the step rank 0's clock says
                        seconds = distributed.agreed(seconds)
                    safe_rng = torch.get_rng_state()
                    if bar is not None:
                        bar.update(1)
                        bar.set_postfix({k: f"{v:.3f}" for k, v in log.items()}, refresh=False)
                    last = step >= config.steps or seconds >= budget
                    if run.validate is not None and config.validate_every and (
                        step % config.validate_every == 0 or last
                    ):
                        validate()
                    if step in options.keep_steps:
                        keep(step)
                    if step % config.save_every == 0 or last:
                        save_state(torch.get_rng_state())
                    if last:
                        break
        except KeyboardInterrupt:  # Ctrl-C, SIGTERM, SIGHUP: keep what was trained, to resume from
            if safe_rng is not None and distributed.is_main():
                save_state(safe_rng)
                print(f"{run.method}: training state of step {step} saved in {state_file}; rerun the same "
                      "command to resume", file=sys.stderr)
            raise
        if bar is not None:
            bar.close()
        net.eval()
        if distributed.is_main():
            out = save_checkpoint(out, method=run.method, config=run.config, net=net,
                                  manifest_hash=dataset.manifest_hash, step=step, train_seconds=seconds,
                                  training=record)  # fmt: skip
        distributed.barrier()  # every rank returns once the checkpoint is there
        return out
