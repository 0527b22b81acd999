"""Every size, stage and assumption of VSIGD, as frozen dataclasses that round-trip via dicts.

Assumptions (no public model code; see the package docstring), each a field here:
* the shape stage is a PointNet VAE + MLP SDF decoder at CPU sizes (Diffusion-SDF's is a triplane
  ConvPointNet, a 2-D conv VAE and a 9-layer decoder: far beyond this budget), KL against
  N(0, latent_std^2) with weight 1e-5 (Diffusion-SDF's stage-1 values);
* the grasp energy reads the latent mean (`ShapeConfig`), frozen after pretraining
  (`StageConfig.freeze_shape`);
* the first `pretrain_fraction` of the shared step budget trains the shape stage alone, the rest
  the grasp energy (same total steps as every other method);
* the object is read in the shared principal frame (`frame`), so the latent is rotation-invariant
  and the sampler SO(3)-equivariant, as for the other methods on this backbone.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from grasp_bench.methods.api import (
    PERTURBATIONS,
    FrameMode,
    LangevinConfig,
    SerialisableConfig,
    check_frame,
)

__all__ = ["ShapeConfig", "EnergySizes", "StageConfig", "VSIGDConfig"]


@dataclass(frozen=True)
class ShapeConfig:
    """The variational shape auto-encoder.

    Attributes:
        num_points: points fed to the encoder.
        scale: normalised frame = (x - cloud centroid) * scale (8, as the other methods).
        point_dims: per-point MLP of the PointNet encoder (max-pooled after the last).
        latent_dim: size of the shape latent.
        decoder_dims: hidden sizes of the SDF decoder MLP on [x, latent].
        latent_std: standard deviation of the latent prior (Diffusion-SDF: 0.25).
        kl_weight: weight of the KL term (Diffusion-SDF: 1e-5).
        frame: "principal" (the cloud read in its principal frame) or "none".
    """

    num_points: int = 1024
    scale: float = 8.0
    point_dims: tuple[int, ...] = (64, 128, 256)
    latent_dim: int = 64
    decoder_dims: tuple[int, ...] = (256, 256, 256)
    latent_std: float = 0.25
    kl_weight: float = 1e-5
    frame: FrameMode = "principal"

    def __post_init__(self) -> None:
        check_frame(self.frame)


@dataclass(frozen=True)
class EnergySizes:
    """The grasp energy's sizes: SE3Dif's at this project's CPU sizes (the same as `se3dif`)."""

    embed_dim: int = 64
    fourier_dim: int = 32
    fourier_scale: float = 30.0
    trunk_dims: tuple[int, ...] = (128, 128)
    feature_dim: int = 16
    head_dim: int = 256


@dataclass(frozen=True)
class StageConfig:
    """The two stages within the shared budget, and the grasp stage's objective.

    Attributes:
        pretrain_fraction: share of the steps that train the shape stage alone.
        freeze_shape: in the grasp stage, keep the shape auto-encoder fixed (else it trains on,
            with its own loss added).
        perturbation, t_min, score_weight: denoising score matching as in `se3dif`.
        sdf_clip: (low, high) clip of predicted and true SDF in the shape loss (normalised units).
    """

    pretrain_fraction: float = 0.3
    freeze_shape: bool = True
    perturbation: Literal["additive", "group"] = "additive"
    t_min: float = 1e-5
    score_weight: float = 0.1
    sdf_clip: tuple[float, float] = (-10.0, 0.6)

    def __post_init__(self) -> None:
        if not 0 <= self.pretrain_fraction < 1:
            raise ValueError(f"pretrain_fraction must be in [0, 1), got {self.pretrain_fraction}")
        if self.perturbation not in PERTURBATIONS:
            raise ValueError(f"perturbation must be one of {PERTURBATIONS}, got {self.perturbation!r}")


@dataclass(frozen=True)
class VSIGDConfig(SerialisableConfig):
    """A VSIGD variant: shape stage, grasp energy, stages and sampler."""

    shape: ShapeConfig = field(default_factory=ShapeConfig)
    energy: EnergySizes = field(default_factory=EnergySizes)
    stages: StageConfig = field(default_factory=StageConfig)
    langevin: LangevinConfig = field(default_factory=LangevinConfig)
