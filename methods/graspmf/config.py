"""Every size and hyper-parameter of GraspMF, as frozen dataclasses that round-trip via dicts
(`SerialisableConfig`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from grasp_bench.methods.api import KeypointBackboneConfig, SerialisableConfig

__all__ = ["ModelConfig", "LossConfig", "GraspMFConfig"]


@dataclass(frozen=True)
class ModelConfig(KeypointBackboneConfig):
    """Network sizes: the shared backbone's (`KeypointBackboneConfig`) and the pose head's.

    Attributes:
        head_dims: hidden sizes of the MLP on the flattened keypoint features.
        rotation_head: "svd" (9-D, nearest rotation) or "gs" (6-D, Gram-Schmidt).
    """

    head_dims: tuple[int, ...] = (256,)
    rotation_head: Literal["svd", "gs"] = "svd"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.rotation_head not in ("svd", "gs"):
            raise ValueError(f"rotation_head must be 'svd' or 'gs', got {self.rotation_head!r}")


@dataclass(frozen=True)
class LossConfig:
    """Algorithm 1 and the auxiliary SDF loss (paper defaults).

    Attributes:
        lambda_cfm: weight of the flow-matching anchor (fixed).
        semi_schedule: "linear" anneals lambda_semi 0 -> 1 over `semi_warmup_fraction` of
            training; "constant" keeps it at 1 (the NoSched ablation).
        semi_warmup_fraction: share of the total steps over which lambda_semi ramps up.
        min_horizon: clamp (1 - t)_min of the anchor scale and of the tail weight w(r).
        time_eps: the 1e-2 of the time samplers (lower end of the rescaling, and the guard
            s, r <- (1 - time_eps) s, r).
        cfm_beta: Beta(a, b) of the anchor time.
        cfm_uniform_prob: weight of U[0, 1] in the anchor-time mixture.
        semi_beta: Beta(a, b) of the semigroup chord length t - s.
        semi_target_bound: radius (normalised units, 4 = 50 cm about the centroid) that bounds
            the translation of the endpoint a semigroup target implies, its rotation then kept
            within pi (`loss.semigroup_residual`); None: the paper's unbounded target, which runs
            away at lr 1e-3.
        rotation_weight: weight of the rotational l1 residual.
        translation_weight: weight of the translational l1 residual.
        prior_translation_std: standard deviation of the translation prior (normalised units).
        use_sdf: add the auxiliary SDF regression (off for the NoSDF ablation).
        sdf_weight: its weight.
        sdf_clip: (low, high) clip of predicted and true SDF, in normalised units (SE3Dif).
    """

    lambda_cfm: float = 1.0
    semi_schedule: Literal["linear", "constant"] = "linear"
    semi_warmup_fraction: float = 0.1
    min_horizon: float = 0.1
    time_eps: float = 1e-2
    cfm_beta: tuple[float, float] = (1.9, 1.0)
    cfm_uniform_prob: float = 0.02
    semi_beta: tuple[float, float] = (1.5, 1.5)
    semi_target_bound: float | None = 4.0
    rotation_weight: float = 1.0
    translation_weight: float = 1.0
    prior_translation_std: float = 1.0
    use_sdf: bool = True
    sdf_weight: float = 1.0
    sdf_clip: tuple[float, float] = (-10.0, 0.6)

    def __post_init__(self) -> None:
        if self.semi_schedule not in ("linear", "constant"):
            raise ValueError(
                f"semi_schedule must be 'linear' or 'constant', got {self.semi_schedule!r}"
            )


@dataclass(frozen=True)
class GraspMFConfig(SerialisableConfig):
    """A GraspMF variant's network and training objective (the checkpoint names the variant).

    Attributes:
        model: network sizes.
        loss: objective.
    """

    model: ModelConfig = field(default_factory=ModelConfig)
    loss: LossConfig = field(default_factory=LossConfig)
