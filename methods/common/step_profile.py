"""Where a training step's time goes, per method: `grasp-bench bench train-step`.

A step is timed exactly as the shared trainer runs it (`trainer.training_step`):
the next batch from the loader, the method's loss, backward, the finite-gradient check and the
Adam update. The loss is split by wrapping the network's entry points for the duration of the
measurement (the loss code itself is untouched):

* `encoder`: `net.encode` (the point encoder, once per object);
* `head`: the network's forward and its SDF head, with gradient;
* `head (no grad)`: the same calls under `torch.no_grad()`: the targets a loss computes from the
  network itself (GraspMF's semigroup composition, BRIDGER's source draws). GraspMF's objective
  has no Jacobian-vector product: its consistency term compares one gradient call with a target
  made of two no-gradient calls (paper Algorithm 1), so this line is where a MeanFlow JVP
  would be;
* `loss (rest)`: everything else inside the loss: Lie maps, interpolants, time and prior draws,
  reductions.

Phases are exclusive: a wrapped call inside another pauses the outer one's clock. `data` holds
`surface sample` (each item's fresh surface cloud, `views.surface_cloud`), reported as its own
line too. Times are medians over the timed steps, in milliseconds; the sum of the phase medians
need not equal the median step.
"""

from __future__ import annotations

import contextlib
import statistics
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torch import nn

from grasp_bench.bench.core.threads import pinned_threads
from grasp_bench.bench.runner.phase_clock import PhaseClock

__all__ = ["PHASES", "StepProfile", "phase_column", "profile_training_steps"]

PHASES = ("data", "surface sample", "encoder", "head", "head (no grad)", "loss (rest)", "backward",
          "check", "optimiser")  # fmt: skip
# Network entry points a loss calls, by the phase they count as (methods name them alike).
_ENTRY_POINTS = {"encode": "encoder", "sdf": "head", "decode_sdf": "head"}


def phase_column(phase: str) -> str:
    """The CSV column of a phase's milliseconds: "head (no grad)" -> "head_no_grad_ms"."""
    return phase.replace(" ", "_").replace("(", "").replace(")", "") + "_ms"


@dataclass(frozen=True)
class StepProfile:
    """One method's step breakdown.

    Attributes:
        method: registered name.
        threads: torch intra-op threads while timing.
        steps: timed steps (after the warm-up).
        step_ms: median wall time of a whole step.
        phase_ms: median ms per phase (`PHASES`; `data` includes `surface sample`).
        losses: the loss of every step, warm-up included (a fixed seed gives the same values).
        macs: multiply-adds of one step, forward and backward (FlopCounterMode FLOPs / 2), or
            None when not counted.
        bare_matmul_ms: the step's matrix products alone, on random tensors of the same shapes and
            layouts (`sampling_breakdown.bare_matmul_ms`): what its arithmetic costs here.
    """

    method: str
    threads: int
    steps: int
    step_ms: float
    phase_ms: dict[str, float]
    losses: tuple[float, ...]
    macs: int | None = None
    bare_matmul_ms: float | None = None

    @property
    def steps_per_second(self) -> float:
        return 1e3 / self.step_ms


@contextlib.contextmanager
def _instrumented(net: nn.Module, clock: PhaseClock) -> Iterator[None]:
    """Count the network's entry points into their phases while the block runs."""
    originals: dict[str, Callable[..., Any]] = {}

    def wrap(name: str, phase: str) -> None:
        fn = getattr(net, name)

        def timed(*args: Any, **kwargs: Any) -> Any:
            label = phase if torch.is_grad_enabled() or phase == "encoder" else f"{phase} (no grad)"
            with clock.phase(label):
                return fn(*args, **kwargs)

        originals[name] = fn
        setattr(net, name, timed)  # an instance attribute shadows the class's method

    for name, phase in _ENTRY_POINTS.items():
        if callable(getattr(net, name, None)):
            wrap(name, phase)
    wrap("forward", "head")  # nn.Module.__call__ looks up self.forward
    try:
        yield
    finally:
        for name in originals:
            delattr(net, name)


@contextlib.contextmanager
def _surface_samples_timed(clock: PhaseClock) -> Iterator[None]:
    """Time the dataset's per-item surface sample (`torch_dataset.surface_cloud`) as its own phase."""
    from grasp_bench.bench.data import torch_dataset

    original = torch_dataset.surface_cloud

    def timed(*args: Any, **kwargs: Any) -> Any:
        with clock.phase("surface sample"):
            return original(*args, **kwargs)

    torch_dataset.surface_cloud = timed
    try:
        yield
    finally:
        torch_dataset.surface_cloud = original


def profile_training_steps(method: str, data: Path | None, steps: int = 30, warmup: int = 5,
                           threads: int = 1, seed: int = 0, data_workers: int = 0,
                           arithmetic: bool = False) -> StepProfile:
    """Run `warmup + steps` training steps of `method` with its shipped settings and time them.

    Args:
        data: dataset folder (None: the embedded dataset).
        data_workers: loader worker processes (0: items are made in this process; their time
            then shows as `data`).
        arithmetic: also count one more step's multiply-adds and time its matrix products alone.
    """
    from grasp_bench.bench.core import registry
    from grasp_bench.bench.data.torch_dataset import GraspDataset, make_loader
    from grasp_bench.methods.common.trainer import training_step

    cls = registry.load_class(method)
    cls.check_trainable()
    config = cls.train_config
    run = cls.training_run(data=data)
    with pinned_threads(threads):
        dataset = GraspDataset(data, "train", n_grasps=config.grasps_per_object, n_points=config.cloud_points,
                               n_sdf=config.sdf_points, rotate=True, seed=seed)  # fmt: skip
        torch.manual_seed(seed)
        net = run.build_network()
        optimizer = torch.optim.Adam(net.parameters(), lr=config.lr)
        loss_fn = run.build_loss()
        net.train()
        clock = PhaseClock()
        step_ms: list[float] = []
        phases: dict[str, list[float]] = {p: [] for p in PHASES}
        losses: list[float] = []
        step, epoch = 0, 0
        with _instrumented(net, clock), _surface_samples_timed(clock):
            while step < warmup + steps:
                dataset.set_epoch(epoch)
                batches = iter(make_loader(dataset, batch_size=config.objects_per_batch, num_workers=data_workers))
                while step < warmup + steps:
                    started = time.perf_counter()
                    with clock.phase("data"):
                        batch = next(batches, None)
                    if batch is None:
                        break
                    total = training_step(net, optimizer, loss_fn, batch, step, config, clock=clock)
                    elapsed = time.perf_counter() - started
                    totals = clock.reset()
                    losses.append(total)
                    if step >= warmup:
                        step_ms.append(elapsed * 1e3)
                        for p in PHASES:
                            phases[p].append(totals.get(p, 0.0) * 1e3)
                    step += 1
                epoch += 1
        phase_ms = {p: statistics.median(v) for p, v in phases.items()}
        phase_ms["data"] += phase_ms["surface sample"]  # data includes its surface sample
        macs = bare = None
        if arithmetic:
            from grasp_bench.bench.runner.sampling_breakdown import bare_matmul_ms, count_arithmetic

            dataset.set_epoch(epoch)
            batch = next(iter(make_loader(dataset, batch_size=config.objects_per_batch)))
            macs, matmuls = count_arithmetic(lambda: training_step(net, optimizer, loss_fn, batch, step, config))
            bare = bare_matmul_ms(matmuls, threads=threads)
        return StepProfile(cls.name, torch.get_num_threads(), steps, statistics.median(step_ms), phase_ms,
                           tuple(losses), macs, bare)  # fmt: skip
