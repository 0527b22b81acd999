"""The one interface every grasp sampler implements.

A sampler is loaded once (`load`), encodes an object once (`encode`), then draws any number of
grasp batches at any budget T from that encoding (`sample`). Poses are 4x4 matrices in the
ACRONYM Franka-hand frame (origin at the hand base, +z approach, fingers along +-x), expressed in
the object frame of the input cloud. The number of network evaluations is counted, not declared:
a sampler routes every network call through its `NFECounter` (see `NFECounter.attach`).
"""

from __future__ import annotations

import abc
import contextlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from grasp_bench.bench.core.errors import GraspBenchError

__all__ = ["ObjectObservation", "SampleResult", "NFECounter", "TrainOptions", "GraspSampler"]


@dataclass(frozen=True)
class ObjectObservation:
    """What a sampler sees of one object.

    Attributes:
        object_id: stable name of the object (used in results, never by a method's maths).
        cloud: (N, 3) float32 surface points in the object frame (metres).
        reference_grasps: (M, 4, 4) successful ground-truth grasps in the same frame, or None.
            Only reference samplers (`oracle`) may read them; learned methods must not.
    """

    object_id: str
    cloud: np.ndarray
    reference_grasps: np.ndarray | None = None

    def __post_init__(self) -> None:
        cloud = np.asarray(self.cloud)
        if cloud.ndim != 2 or cloud.shape[1] != 3 or len(cloud) == 0:
            raise ValueError(f"cloud of {self.object_id!r} must be (N, 3) with N > 0, got {cloud.shape}")
        if not np.isfinite(cloud).all():
            raise ValueError(f"cloud of {self.object_id!r} has non-finite points")
        object.__setattr__(self, "cloud", cloud.astype(np.float32, copy=False))
        if self.reference_grasps is not None:
            ref = np.asarray(self.reference_grasps, dtype=np.float64)
            if ref.ndim != 3 or ref.shape[1:] != (4, 4):
                raise ValueError(f"reference_grasps must be (M, 4, 4), got {ref.shape}")
            object.__setattr__(self, "reference_grasps", ref)


@dataclass(frozen=True)
class SampleResult:
    """A batch of grasps and what it cost.

    Attributes:
        poses: (n, 4, 4) float64 grasp poses in the object frame.
        nfe: network evaluations actually made for this batch (as counted).
    """

    poses: np.ndarray
    nfe: int


@dataclass
class NFECounter:
    """Counts network evaluations. Attach it to a torch module or wrap a plain callable."""

    count: int = 0
    _handles: list[Any] = field(default_factory=list, repr=False)

    def increment(self, k: int = 1) -> None:
        self.count += k

    def reset(self) -> None:
        self.count = 0

    def attach(self, module: Any) -> Any:
        """Count every forward call of a torch module (via a forward pre-hook); returns it."""
        self._handles.append(module.register_forward_pre_hook(lambda *_: self.increment()))
        return module

    def wrap(self, fn: Any) -> Any:
        """A callable that counts one evaluation per call of `fn`."""

        def counted(*args: Any, **kwargs: Any) -> Any:
            self.increment()
            return fn(*args, **kwargs)

        return counted


@dataclass(frozen=True)
class TrainOptions:
    """What `grasp-bench train METHOD` passes to a method's trainer.

    Attributes:
        out: checkpoint file to write (the trainer keeps its resumable state beside it).
        data: dataset folder (None: the embedded default).
        seed: seed of every random draw of training.
        resume: continue from the saved state when one matches, instead of starting over.
        progress: show a progress bar with the losses.
        steps, lr, objects_per_batch, grasps_per_object, threads, budget_minutes,
        validate_every: overrides of the method's shipped training settings (None: keep it).
        observation: what each training item shows the network, as `--observation` names it:
            "full" (surface clouds) or "partial" (single views); `TrainConfig.observation`. None
            keeps the method's shipped setting (full clouds).
        device: torch device to train on (`bench.core.devices.resolve_device` output). Resuming
            is exact on the CPU; on a GPU the random draws of the loss come from the CUDA
            generator, which the state does not hold, so a resumed run continues but is not
            bit-identical to an uninterrupted one.
        shards: the equal shards each batch is cut into, each with a random stream of its own,
            the gradients averaged over them (`methods.common.distributed`): one per process under
            torchrun, or taken in turn by one process, which then trains the same run as that
            many processes. None: one per process (the world size; 1 outside torchrun).
        keep_steps: steps at which a copy of the checkpoint is kept along the way
            (`methods.common.trainer.kept_checkpoint_path`), increasing, none beyond the run's
            steps; they change nothing of the training itself.
        across_kernels: resume a state made under other kernels (another CPU) under this
            process's, recording the step where they changed (`kernel_changes` in the state and
            in every checkpoint after it); the same recipe, no longer the bits of one machine.
    """

    out: Path
    data: Path | None = None
    steps: int | None = None
    seed: int = 0
    resume: bool = True
    progress: bool = True
    lr: float | None = None
    objects_per_batch: int | None = None
    grasps_per_object: int | None = None
    threads: int | None = None
    budget_minutes: float | None = None
    validate_every: int | None = None
    observation: str | None = None
    device: str = "cpu"
    shards: int | None = None
    keep_steps: tuple[int, ...] = ()
    across_kernels: bool = False


class GraspSampler(abc.ABC):
    """Base class of all samplers; subclasses are registered as `grasp_bench.methods` entry points.

    Class attributes a subclass sets:
        name: registry name (the entry-point name).
        description: one line for `grasp-bench methods`.
        native_T: the step budget the method's paper uses.
        nfe_per_step: network evaluations per step (0 for samplers without a network).
        needs_checkpoint: whether `load` requires trained weights.
        checkpoint_file: default file name looked up in the checkpoint directory.
        needs_grad: sampling differentiates through the network (e.g. Langevin steps on an
            energy): `encode` and `sample` then run with autograd on; otherwise in
            `torch.inference_mode()`. The sweep, `bench latency` and the contract all run the
            sampler under `grad_mode()`, so they time and test the same thing.
        is_reference: a reference sampler (ground truth, prior): the bound that reports read the
            methods against, drawn but never on a Pareto frontier.
        ignores_budget: the samples do not depend on T, so the sweep runs it once per object,
            at `native_T`, and the budget plots draw it as a level.
        report_budgets: budgets the main table shows besides `native_T` (e.g. one-step rows).
        variant_of: the registered method this one is an ablation or variant of (e.g.
            `graspmf-gs` of `graspmf`), or None. The default sweep and `bench latency` run the
            methods themselves and leave variants out; `--methods NAME` or `--methods all`
            runs them.
        weights_of: for a sampling variant, the registered method whose checkpoint it samples
            with other sampler settings (e.g. `se3dif-fit` of `se3dif`), so it trains nothing
            of its own; None for every method with weights of its own.
        main_row: a variant that reports show beside the methods, in the main table and the
            plots, rather than in the variants' table: another public sampler of a method's
            weights (`se3dif-fit`, `vsigd-fit`: the public SE3Dif script's sampling). Ablations
            and diagnoses keep False. The default sweep still leaves it out, as every variant.
    """

    name: ClassVar[str]
    description: ClassVar[str]
    native_T: ClassVar[int]
    nfe_per_step: ClassVar[int]
    needs_checkpoint: ClassVar[bool] = True
    checkpoint_file: ClassVar[str | None] = None
    needs_grad: ClassVar[bool] = False
    is_reference: ClassVar[bool] = False
    ignores_budget: ClassVar[bool] = False
    report_budgets: ClassVar[tuple[int, ...]] = ()
    variant_of: ClassVar[str | None] = None
    weights_of: ClassVar[str | None] = None
    main_row: ClassVar[bool] = False

    def __init__(self) -> None:
        self.nfe = NFECounter()

    # -- construction -------------------------------------------------------------------------
    @classmethod
    @abc.abstractmethod
    def load(cls, checkpoint: Path | None = None, device: str = "cpu") -> GraspSampler:
        """Build the sampler from a checkpoint (None for samplers that need no weights).

        Raises:
            CheckpointMissingError: if `needs_checkpoint` and no checkpoint is given.
        """

    @classmethod
    def for_tests(cls) -> GraspSampler:
        """A small instance for contract tests; learned methods return untrained weights."""
        return cls.load(None)

    @classmethod
    def train(cls, options: TrainOptions) -> Path:
        """Train weights for this method and write its checkpoint; returns the checkpoint path.

        Methods without training (reference samplers) keep this default.
        """
        raise NotImplementedError(f"method {cls.name!r} has no trainer")

    @classmethod
    def checkpoint_record(cls, checkpoint: Path) -> dict[str, Any] | None:
        """What `checkpoint` says of the training that made it: `step`, `train_seconds` (None if
        unknown) and `training` (the trainer's record of its run, None if it has none); None for
        a method whose checkpoints record nothing of the kind. A sweep of kept checkpoints
        (`bench.runner.series`) reads it."""
        return None

    @classmethod
    def is_trainable(cls) -> bool:
        """Whether the class overrides `train` and has weights of its own (`weights_of` is None)."""
        return cls.weights_of is None and cls.train.__func__ is not GraspSampler.train.__func__

    @classmethod
    def check_trainable(cls) -> None:
        """Raise `GraspBenchError` saying why this method cannot be trained; nothing if it can."""
        if cls.weights_of is not None:
            raise GraspBenchError(f"method {cls.name!r} trains nothing: it samples the weights of "
                                  f"{cls.weights_of!r} with other sampler settings; train {cls.weights_of!r} instead")
        if not cls.is_trainable():
            raise GraspBenchError(f"method {cls.name!r} has no trainer (it needs no weights)")

    @classmethod
    def report_info(cls) -> dict[str, Any]:
        """The metadata a sweep stores for its report: budgets, reference or not, the method a
        variant belongs to (its table of variants) and whether it is a main row all the same."""
        return {"native_T": cls.native_T, "is_reference": cls.is_reference,
                "ignores_budget": cls.ignores_budget, "report_budgets": list(cls.report_budgets),
                "variant_of": cls.variant_of, "main_row": cls.main_row}  # fmt: skip

    def grad_mode(self) -> contextlib.AbstractContextManager:
        """The autograd mode `encode` and `sample` run under (see `needs_grad`)."""
        import torch

        return torch.enable_grad() if self.needs_grad else torch.inference_mode()

    # -- sampling -----------------------------------------------------------------------------
    @abc.abstractmethod
    def encode(self, observation: ObjectObservation) -> Any:
        """Per-object work done once (e.g. the point-cloud encoder); the result is opaque."""

    @abc.abstractmethod
    def _sample(self, encoding: Any, n: int, T: int, seed: int) -> np.ndarray:
        """Draw n grasps at budget T from a generator seeded with `seed`; returns (n, 4, 4).

        Every network call must go through `self.nfe` (attached module or wrapped callable).
        """

    def sample(self, encoding: Any, n: int, T: int | None = None, seed: int = 0) -> SampleResult:
        """Draw `n` grasps at budget `T` (default: `native_T`), deterministically for `seed`.

        Returns:
            SampleResult with poses (n, 4, 4) float64 and the counted NFE.
        """
        T = self.native_T if T is None else T
        if n < 1 or T < 1:
            raise ValueError(f"n and T must be positive, got n={n}, T={T}")
        self.nfe.reset()
        poses = self._sample(encoding, n, T, seed)
        poses = np.asarray(poses, dtype=np.float64)
        return SampleResult(poses=poses, nfe=self.nfe.count)

    def expected_nfe(self, T: int) -> int:
        """NFE a batch at budget T should cost; contract tests compare it with the count."""
        return T * self.nfe_per_step
