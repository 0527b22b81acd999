"""`TorchSampler`: the base of every learned method (a torch network behind `GraspSampler`).

It owns what every learned method would otherwise copy: `load` from the one checkpoint format
(with its checks), the seeded small `for_tests` instance, NFE counting (the network's forward
calls), the device, the gradient mode, and `train` through the shared trainer. A method writes
its config dataclass, `build_network`, `build_loss`, `encode` and `_sample`; nothing else.
"""

from __future__ import annotations

import abc
from pathlib import Path
from typing import Any, ClassVar

import torch
from torch import nn

from grasp_bench.bench.core.errors import CheckpointMissingError, GraspBenchError
from grasp_bench.bench.core.interface import GraspSampler, TrainOptions
from grasp_bench.methods.common.checkpoint import read_checkpoint, weights_mismatch
from grasp_bench.methods.common.trainer import LossFn, TrainConfig, TrainingRun
from grasp_bench.methods.common.trainer import train as run_training
from grasp_bench.methods.common.validation import sampler_validation

__all__ = ["TorchSampler"]


class TorchSampler(GraspSampler):
    """A sampler built around one torch network, trained by the shared trainer.

    Class attributes, besides `GraspSampler`'s:
        default_config: the shipped config (a frozen dataclass with `to_dict`/`from_dict`,
            e.g. a `SerialisableConfig`); its class parses checkpoint configs.
        train_config: the shipped training settings.
        sampling_changes: for a sampling variant (`weights_of` set), the config fields it
            changes on the checkpoint's config when loading (`config.with_changes(**...)`), e.g.
            `{"fit_steps": 50}`; they must be sampler settings, since the weights are not its own.

    Args:
        net: the network; its forward calls are counted as NFE, so route every network
            evaluation of `_sample` through `self.net(...)`.
        config: the method's config.
        device: torch device of the network.
    """

    needs_checkpoint: ClassVar[bool] = True
    default_config: ClassVar[Any]
    # The shipped training settings, the same for every method (fairness), with the validation
    # curve every 1000 steps.
    train_config: ClassVar[TrainConfig] = TrainConfig(validate_every=1000)
    sampling_changes: ClassVar[dict[str, Any]] = {}

    def __init__(self, net: nn.Module, config: Any, device: str = "cpu") -> None:
        super().__init__()
        self.config = config
        self.device = torch.device(device)
        self.net = self.nfe.attach(net.to(self.device).eval())

    # -- what a method supplies -----------------------------------------------------------------
    @classmethod
    @abc.abstractmethod
    def build_network(cls, config: Any) -> nn.Module:
        """The untrained network of `config` (draws its initial weights from torch's RNG)."""

    @classmethod
    @abc.abstractmethod
    def build_loss(cls, config: Any) -> LossFn:
        """The training loss of `config`: `loss(net, batch, step, total_steps)` (see `LossFn`);
        `batch` is what `grasp_bench.bench.data.make_loader` yields."""

    @classmethod
    def test_config(cls) -> Any:
        """The config of `for_tests` (override with small sizes for a fast contract)."""
        return cls.default_config

    # -- what the base provides -----------------------------------------------------------------
    @classmethod
    def load(cls, checkpoint: Path | None = None, device: str = "cpu") -> TorchSampler:
        """The sampler of a checkpoint written by `train`.

        Raises:
            CheckpointMissingError: `checkpoint` is None.
            GraspBenchError: unreadable, another method's, or weights that do not fit the config.
        """
        if checkpoint is None:
            raise CheckpointMissingError(f"{cls.name} needs trained weights (a {cls.checkpoint_file} checkpoint)")
        ckpt = read_checkpoint(checkpoint, device)
        owner = cls.weights_of or cls.name
        if ckpt.method != owner:
            raise GraspBenchError(f"{checkpoint} holds a {ckpt.method!r} model, not {owner!r}")
        try:
            config = cls._with_sampling_changes(type(cls.default_config).from_dict(ckpt.config))
            net = cls.build_network(config)
            if (mismatch := weights_mismatch(net.state_dict(), ckpt.weights)) is not None:
                raise GraspBenchError(f"{checkpoint} does not fit {cls.name}'s network built from its "
                                      f"config: {mismatch}; is it another architecture's checkpoint?")
            net.load_state_dict(ckpt.weights)
        except GraspBenchError:
            raise
        except (TypeError, ValueError, KeyError, RuntimeError) as exc:
            message = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise GraspBenchError(f"{checkpoint} does not fit {cls.name}'s config and network ({message})") from None
        return cls(net, config, device)

    @classmethod
    def checkpoint_record(cls, checkpoint: Path) -> dict[str, Any] | None:
        """The step, training time and trainer's record (`training`) a checkpoint holds."""
        ckpt = read_checkpoint(checkpoint)
        return {"step": ckpt.step, "train_seconds": ckpt.train_seconds, "training": ckpt.training}

    @classmethod
    def for_tests(cls) -> TorchSampler:
        """An untrained `test_config()` instance with fixed initial weights (seed 0)."""
        config = cls._with_sampling_changes(cls.test_config())
        with torch.random.fork_rng():
            torch.manual_seed(0)
            net = cls.build_network(config)
        return cls(net, config)

    @classmethod
    def _with_sampling_changes(cls, config: Any) -> Any:
        """`config` with this class's `sampling_changes` applied (unchanged for most methods)."""
        return config.with_changes(**cls.sampling_changes) if cls.sampling_changes else config

    @classmethod
    def training_run(cls, config: Any | None = None, data: Path | None = None) -> TrainingRun:
        """What the shared trainer needs from this method (default: the shipped config), with
        the common validation curve (`methods.common.validation`) at T = 1 and `native_T`."""
        config = cls.default_config if config is None else config
        def sampler(net: nn.Module) -> TorchSampler:  # on the device the network trains on
            return cls(net, config, str(next(net.parameters()).device))

        validate = sampler_validation(sampler, data, budgets=tuple(sorted({1, cls.native_T})))
        return TrainingRun(cls.name, config, lambda: cls.build_network(config), lambda: cls.build_loss(config),
                           validate)  # fmt: skip

    @classmethod
    def train(cls, options: TrainOptions, config: Any | None = None, train_config: TrainConfig | None = None) -> Path:
        """Train on the dataset's train split with the shipped settings (`options` overrides
        them; `config` and `train_config` replace the shipped ones, e.g. for small tests).

        Raises:
            GraspBenchError: a sampling variant (`weights_of`), which has no weights of its own.
        """
        cls.check_trainable()
        return run_training(cls.training_run(config, options.data), train_config or cls.train_config, options)
