"""Every size and hyper-parameter of BRIDGER, as frozen dataclasses that round-trip via dicts."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from grasp_bench.methods.api import KeypointBackboneConfig, SerialisableConfig

__all__ = ["BridgerModelConfig", "InterpolantConfig", "IntegratorConfig", "CVAESourceConfig", "BridgerConfig",
           "BridgerCVAEConfig", "SOURCES", "INTEGRATORS"]  # fmt: skip

SOURCES = ("heuristic", "gaussian", "cvae")
INTEGRATORS = ("sde_vs", "sde_bs", "ode")


@dataclass(frozen=True)
class BridgerModelConfig(KeypointBackboneConfig):
    """Network sizes: the shared backbone at the sizes of graspmf and se3dif.

    Attributes (besides the backbone's, `KeypointBackboneConfig`):
        head_dim: hidden size of each head Linear -> LayerNorm -> ReLU -> Linear (public: 512).
    """

    head_dim: int = 256


@dataclass(frozen=True)
class InterpolantConfig:
    """The stochastic interpolant, its source and the training losses (public grasp settings).

    Attributes:
        noise_scale: d of z = d N(0, I) (the grasp code's 0.3).
        t_clip: (low, high) clip of the time (0.001, 0.999).
        gamma_eps: the 1e-4 under the square root of gamma'(t).
        gamma_inv_max: clamp of 1 / gamma(t) (200).
        source: "heuristic" (a gripper outside the object looking at its centre), "gaussian"
            (x0 ~ N(0, I_6)) or "cvae" (the learned source, `cvae`; only in a
            `BridgerCVAEConfig`, which carries its sizes).
        source_margin: the heuristic source's distance beyond the farthest cloud point (0.5,
            normalised units).
        use_sdf: add the SDF regression on the trunk's point features (the public
            `["sdf_loss", "si_loss"]`).
        sdf_weight: its weight.
        sdf_clip: (low, high) clip of predicted and true SDF, normalised units.
    """

    noise_scale: float = 0.3
    t_clip: tuple[float, float] = (1e-3, 1.0 - 1e-3)
    gamma_eps: float = 1e-4
    gamma_inv_max: float = 200.0
    source: Literal["heuristic", "gaussian", "cvae"] = "heuristic"
    source_margin: float = 0.5
    use_sdf: bool = True
    sdf_weight: float = 1.0
    sdf_clip: tuple[float, float] = (-10.0, 0.6)

    def __post_init__(self) -> None:
        if self.source not in SOURCES:
            raise ValueError(f"source must be one of {SOURCES}, got {self.source!r}")


@dataclass(frozen=True)
class IntegratorConfig:
    """The sampler (public `Grasp_SI` with `sde_vs`).

    Attributes:
        integrator: "sde_vs" (drift from the velocity and score heads, the public default),
            "sde_bs" (the drift head plus the score) or "ode" (x <- x + b dt on the drift head).
        score_weight: the public score weight (5.0), times the ramp below.
        score_ramp: (first, last) of the per-step factor linspace(first, last, T + 1)[k] (5 -> 1).
        late_fraction: steps k > late_fraction * T inject noise scaled by `late_noise` (0.7).
        late_noise: that factor (0.01).
    """

    integrator: Literal["sde_vs", "sde_bs", "ode"] = "sde_vs"
    score_weight: float = 5.0
    score_ramp: tuple[float, float] = (5.0, 1.0)
    late_fraction: float = 0.7
    late_noise: float = 0.01

    def __post_init__(self) -> None:
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {INTEGRATORS}, got {self.integrator!r}")


@dataclass(frozen=True)
class BridgerConfig(SerialisableConfig):
    """A BRIDGER variant: network, interpolant and sampler.

    Attributes:
        model: network sizes.
        interpolant: the interpolant, source and losses.
        integrator: the sampler.
    """

    model: BridgerModelConfig = field(default_factory=BridgerModelConfig)
    interpolant: InterpolantConfig = field(default_factory=InterpolantConfig)
    integrator: IntegratorConfig = field(default_factory=IntegratorConfig)

    def __post_init__(self) -> None:
        if self.interpolant.source == "cvae" and getattr(self, "cvae", None) is None:
            raise ValueError("the cvae source needs its sizes: use BridgerCVAEConfig (the bridger-cvae variant)")


@dataclass(frozen=True)
class CVAESourceConfig:
    """The learned source (public `pcl_cvae`, at this project's CPU sizes): a conditional VAE over
    the 6-D grasp coordinates, conditioned on the object code, trained with the interpolant in
    the same steps (`methods.bridger.cvae`).

    Attributes:
        latent_dim: size of the latent (public: 128).
        hidden_dim: width of the encoder's and decoder's two hidden layers (public: 512).
        kl_rate: the KL weight beta grows by this much per step (public: 1e-4) ...
        kl_max: ... up to this value (public: 0.1).
        weight: factor of the CVAE loss (reconstruction MSE + beta KL) in the total.
        std_clip: (low, high) clamp of the encoder's softplus standard deviation (public).
    """

    latent_dim: int = 16
    hidden_dim: int = 256
    kl_rate: float = 1e-4
    kl_max: float = 0.1
    weight: float = 1.0
    std_clip: tuple[float, float] = (0.01, 10.0)

    def __post_init__(self) -> None:
        if self.latent_dim < 1 or self.hidden_dim < 1 or self.kl_rate < 0 or self.kl_max < 0:
            raise ValueError("the CVAE needs latent_dim, hidden_dim >= 1 and kl_rate, kl_max >= 0")


@dataclass(frozen=True)
class BridgerCVAEConfig(BridgerConfig):
    """BRIDGER with the learned CVAE source (the `bridger-cvae` variant). A subclass, so that the
    shipped `bridger` config (and so its checkpoint and resumable state) is unchanged.

    Attributes:
        cvae: the source's sizes and loss weights.
    """

    interpolant: InterpolantConfig = field(default_factory=lambda: InterpolantConfig(source="cvae"))
    cvae: CVAESourceConfig = field(default_factory=CVAESourceConfig)
