"""Every size and hyper-parameter of EquiGraspFlow, as frozen dataclasses that round-trip via dicts."""

from __future__ import annotations

from dataclasses import dataclass, field

from grasp_bench.methods.api import SerialisableConfig

__all__ = ["EGFModelConfig", "EGFFlowConfig", "EGFConfig"]


@dataclass(frozen=True)
class EGFModelConfig:
    """Network sizes (CPU sizes; the public ones in brackets).

    Attributes:
        num_points: points fed to the encoder, a subset of the training cloud (public: 1024).
        scale: normalised frame = (x - cloud centroid) * scale (public: 8).
        k: neighbours of the dynamic kNN graph, rebuilt in feature space at every layer (40).
        encoder_dims: vector channels of the edge-convolution layers (21, 21, 42, 85, 170).
        code_channels: vector channels of the object code z (341).
        field_dims: vector channels of the velocity field's hidden layers (256, 256, 128, 128, 128).
        negative_slope: leak of every VN leaky ReLU (0.2).
        invariant_dims: hidden sizes of the invariant head (`model`; not in the public code, which
            is `()`).
        embed_dim: size of the invariant head's time embedding.
        fourier_dim: its random Fourier features.
        fourier_scale: their frequency standard deviation (times in [0, 1]).
        keep_size: scale the unit-RMS object code by the cloud's RMS radius (an invariant), so
            that the code's magnitude grows with the object's size as the public VN-DGCNN code's
            does (unit RMS alone leaves the field blind to size). False reproduces checkpoints
            trained before the option existed (their config lacks it); the shipped recipe
            (`EGFSampler.default_config`) sets it.
    """

    num_points: int = 512
    scale: float = 8.0
    k: int = 16
    encoder_dims: tuple[int, ...] = (16, 16, 32, 32)
    code_channels: int = 64
    field_dims: tuple[int, ...] = (64, 64, 64, 64)
    negative_slope: float = 0.2
    invariant_dims: tuple[int, ...] = (128, 128)
    embed_dim: int = 32
    fourier_dim: int = 16
    fourier_scale: float = 1.0
    keep_size: bool = False

    def __post_init__(self) -> None:
        if self.k < 1 or not self.encoder_dims or not self.field_dims or self.code_channels < 1:
            raise ValueError("k, code_channels and every layer list must be positive and non-empty")


@dataclass(frozen=True)
class EGFFlowConfig:
    """Flow matching, guidance and prior (public settings).

    Attributes:
        p_uncond: probability that an object's code is zeroed in a training batch (0.2).
        guidance: guidance weight w of v = (1 - w) v(0) + w v(z) when sampling (2.0, full clouds);
            w = 1 samples the conditional field alone, one evaluation per stage.
        prior_translation_std: std of the N(0, std^2 I) translation prior, normalised units (1).
    """

    p_uncond: float = 0.2
    guidance: float = 2.0
    prior_translation_std: float = 1.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.p_uncond < 1.0:
            raise ValueError(f"p_uncond must be in [0, 1), got {self.p_uncond}")

    @property
    def guided(self) -> bool:
        """Whether sampling evaluates the unconditional field as well."""
        return self.guidance != 1.0


@dataclass(frozen=True)
class EGFConfig(SerialisableConfig):
    """An EquiGraspFlow variant: network and flow settings.

    Attributes:
        model: network sizes.
        flow: flow matching, guidance and prior.
    """

    model: EGFModelConfig = field(default_factory=EGFModelConfig)
    flow: EGFFlowConfig = field(default_factory=EGFFlowConfig)
