"""The template's settings: every size and hyper-parameter in one frozen dataclass, written
into each checkpoint and read back from it (`SerialisableConfig` round-trips nested dataclasses
and tuples)."""

from __future__ import annotations

from dataclasses import dataclass

from grasp_bench.methods.api import SerialisableConfig


@dataclass(frozen=True)
class TemplateConfig(SerialisableConfig):
    """Attributes:
    num_points: points the cloud is resampled to before it is encoded.
    scale: the normalised frame's factor (metres x scale), shared with the data batches.
    hidden: widths of the velocity MLP's hidden layers.
    prior_std: standard deviation of the Gaussian translation prior, normalised units.
    """

    num_points: int = 64
    scale: float = 8.0
    hidden: tuple[int, ...] = (16,)
    prior_std: float = 1.0
