"""Every size and hyper-parameter of SE3Dif, as frozen dataclasses that round-trip via dicts."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from grasp_bench.methods.api import (
    PERTURBATIONS,
    KeypointBackboneConfig,
    LangevinConfig,
    SerialisableConfig,
)

__all__ = ["EnergyModelConfig", "DenoisingLossConfig", "SE3DifConfig"]


@dataclass(frozen=True)
class EnergyModelConfig(KeypointBackboneConfig):
    """Network sizes: the project's CPU sizes, the same as GraspMF's wherever the two papers use
    the same part (SE3Dif's VN encoder, keypoints and Fourier time features).

    Attributes (besides the backbone's, `KeypointBackboneConfig`):
        head_dim: hidden size of the energy head Linear -> LayerNorm -> ReLU -> Linear (SE3Dif: 512).
    """

    head_dim: int = 256


@dataclass(frozen=True)
class DenoisingLossConfig:
    """Denoising score matching and the auxiliary SDF loss.

    Attributes:
        perturbation: "additive", the public point-cloud configuration (noise added to the 6-D
            coordinates [p, log R], `ProjectedSE3DenoisingLoss`), or "group", the paper's Lie-group
            Gaussian (R Exp(sigma eps_R), p + sigma eps_p); the target is eps / sigma either way.
        t_min: lower end of the uniform training time t ~ U(t_min, 1).
        score_weight: factor of the L1 score loss (the public code divides by 10).
        use_sdf: add the SDF regression on the trunk's point features.
        sdf_weight: its weight.
        sdf_clip: (low, high) clip of predicted and true SDF, normalised units.
    """

    perturbation: Literal["additive", "group"] = "additive"
    t_min: float = 1e-5
    score_weight: float = 0.1
    use_sdf: bool = True
    sdf_weight: float = 1.0
    sdf_clip: tuple[float, float] = (-10.0, 0.6)

    def __post_init__(self) -> None:
        if self.perturbation not in PERTURBATIONS:
            raise ValueError(f"perturbation must be one of {PERTURBATIONS}, got {self.perturbation!r}")
        if not 0 < self.t_min < 1:
            raise ValueError(f"t_min must be in (0, 1), got {self.t_min}")


@dataclass(frozen=True)
class SE3DifConfig(SerialisableConfig):
    """An SE3Dif variant: network, training objective and sampler.

    Attributes:
        model: network sizes.
        loss: objective.
        langevin: sampler settings.
    """

    model: EnergyModelConfig = field(default_factory=EnergyModelConfig)
    loss: DenoisingLossConfig = field(default_factory=DenoisingLossConfig)
    langevin: LangevinConfig = field(default_factory=LangevinConfig)
