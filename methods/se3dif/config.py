"""Every size and hyper-parameter of SE3Dif, as frozen dataclasses that round-trip via dicts."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, Literal

from grasp_bench.methods.common.config_io import SerialisableConfig
from grasp_bench.methods.common.object_frame import FRAME_MODES, FrameMode
from grasp_bench.methods.common.point_encoder import VNEncoderConfig

__all__ = ["EnergyModelConfig", "DenoisingLossConfig", "LangevinConfig", "SE3DifConfig"]


@dataclass(frozen=True)
class EnergyModelConfig:
    """Network sizes: the project's CPU sizes, the same as GraspMF's wherever the two papers use
    the same part (SE3Dif's VN encoder, keypoints and Fourier time features).

    Attributes:
        num_points: points fed to the encoder.
        scale: normalised frame = (x - cloud centroid) * scale (SE3Dif: 8).
        encoder: VN point-cloud encoder sizes.
        embed_dim: size of the keypoint and time embeddings (added).
        fourier_dim: random Fourier features of the time.
        fourier_scale: standard deviation of the Fourier frequencies (SE3Dif: 30).
        trunk_dims: hidden sizes of the per-point MLP on [z, embedding, point] (SE3Dif: 8 x 512).
        feature_dim: per-point feature read by the energy and SDF heads (SE3Dif: 7).
        head_dim: hidden size of the energy head Linear -> LayerNorm -> ReLU -> Linear (SE3Dif: 512).
        frame: the shared backbone mode (`methods.common.object_frame`), "principal" or "none".
    """

    num_points: int = 1024
    scale: float = 8.0
    encoder: VNEncoderConfig = field(default_factory=VNEncoderConfig)
    embed_dim: int = 64
    fourier_dim: int = 32
    fourier_scale: float = 30.0
    trunk_dims: tuple[int, ...] = (128, 128)
    feature_dim: int = 16
    head_dim: int = 256
    frame: FrameMode = "principal"

    def __post_init__(self) -> None:
        if self.frame not in FRAME_MODES:
            raise ValueError(f"frame must be one of {FRAME_MODES}, got {self.frame!r}")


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
        if self.perturbation not in ("additive", "group"):
            raise ValueError(f"perturbation must be 'additive' or 'group', got {self.perturbation!r}")
        if not 0 < self.t_min < 1:
            raise ValueError(f"t_min must be in (0, 1), got {self.t_min}")


@dataclass(frozen=True)
class LangevinConfig:
    """Annealed Langevin dynamics (the public `Grasp_AnnealedLD`).

    At outer step i of T: phase = (T - i) / T + phase_eps, step c = step_scale *
    sigma(phase)^2 / sigma(phase_eps)^2, then `inner_steps` updates
    delta = -(c / 2) grad E + sqrt(c) * noise_scale * N(0, I), R <- Exp(delta_R) R, p <- p + delta_p.

    Attributes:
        inner_steps: energy gradients per outer step (the public scripts: 2).
        step_scale: the 1e-3 of the step size.
        phase_eps: the 1e-3 added to the phase.
        noise_scale: the 0.5 on the injected noise.
        fit_steps: noise-free steps at the end (the public T_fit = 50); 0, the default, turns them
            off. When on they count in the NFE.
        fit_step: their fixed step c (public: 0.003).
    """

    inner_steps: int = 2
    step_scale: float = 1e-3
    phase_eps: float = 1e-3
    noise_scale: float = 0.5
    fit_steps: int = 0
    fit_step: float = 0.003

    def __post_init__(self) -> None:
        if self.inner_steps < 1 or self.fit_steps < 0:
            raise ValueError("inner_steps must be >= 1 and fit_steps >= 0")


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

    def with_changes(self, **changes: Any) -> SE3DifConfig:
        """Copy with fields of `model`, `loss` and/or `langevin` replaced by name."""
        parts = {"model": self.model, "loss": self.loss, "langevin": self.langevin}
        for key, value in changes.items():
            owner = next((k for k, part in parts.items() if key in part.__dataclass_fields__), None)
            if owner is None:
                raise ValueError(f"unknown SE3Dif setting {key!r}")
            parts[owner] = replace(parts[owner], **{key: value})
        return replace(self, **parts)
