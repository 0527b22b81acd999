"""GraspMF samplers (`graspmf` and its ablations) on the shared `TorchSampler` base."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import torch

from grasp_bench.methods.api import (
    BACKBONE_TEST_SIZES,
    ObjectCode,
    ObjectObservation,
    TorchSampler,
    encode_object,
    poses_in_metres,
    sample_prior,
)
from grasp_bench.methods.graspmf.config import GraspMFConfig, LossConfig, ModelConfig
from grasp_bench.methods.graspmf.flow import sample_flow_map
from grasp_bench.methods.graspmf.loss import GraspMFLoss
from grasp_bench.methods.graspmf.model import GraspMFNet

__all__ = [
    "GraspMFSampler",
    "GraspMFGSSampler",
    "GraspMFNoSDFSampler",
    "GraspMFNoSchedSampler",
    "GraspMFPlainSampler",
]

# Sizes of the untrained network that `for_tests` builds (fast on a CPU).
_TEST_SIZES = dict(BACKBONE_TEST_SIZES, head_dims=(64,))


class GraspMFSampler(TorchSampler):
    """GraspMF: Riemannian MeanFlow on SO(3) x R^3, one network evaluation per step."""

    name: ClassVar[str] = "graspmf"
    description: ClassVar[str] = "GraspMF: Riemannian MeanFlow flow map on SO(3)xR3 (SVD head)"
    native_T: ClassVar[int] = 5
    nfe_per_step: ClassVar[int] = 1
    checkpoint_file: ClassVar[str | None] = "graspmf.pt"
    report_budgets: ClassVar[tuple[int, ...]] = (1, 5)  # the paper's one-step and T = 5 rows
    default_config: ClassVar[GraspMFConfig] = GraspMFConfig()
    config: GraspMFConfig
    net: GraspMFNet

    @classmethod
    def build_network(cls, config: GraspMFConfig) -> GraspMFNet:
        return GraspMFNet(config.model)

    @classmethod
    def build_loss(cls, config: GraspMFConfig) -> GraspMFLoss:
        """Algorithm 1: flow-matching anchor + semigroup consistency (+ the SDF term)."""
        return GraspMFLoss(config)

    @classmethod
    def test_config(cls) -> GraspMFConfig:
        return cls.default_config.with_changes(**_TEST_SIZES)

    def encode(self, observation: ObjectObservation) -> ObjectCode:
        """Resamples the cloud to `num_points`, re-centres it and runs the encoder once."""
        model = self.config.model
        return encode_object(self.net, observation.object_id, observation.cloud, model.num_points, model.scale,
                             self.device)[0]  # fmt: skip

    def _sample(self, encoding: ObjectCode, n: int, T: int, seed: int) -> np.ndarray:
        """Prior draw (seeded) -> T flow-map steps -> poses in the object frame, (n, 4, 4)."""
        generator = torch.Generator().manual_seed(seed)
        std = self.config.loss.prior_translation_std
        R0, p0 = sample_prior(n, generator=generator, translation_std=std)
        with torch.no_grad():
            R, p = sample_flow_map(
                lambda R, p, s, t: self.net(encoding.z, encoding.frame, R, p, s, t),
                R0.to(self.device),
                p0.to(self.device),
                T,
            )
        return poses_in_metres(R, p, encoding.centroid, self.config.model.scale)


class GraspMFGSSampler(GraspMFSampler):
    """Ablation: 6-D rotation head with Gram-Schmidt instead of the 9-D SVD projection."""

    name = "graspmf-gs"
    variant_of = "graspmf"
    description = "GraspMF ablation: 6-D Gram-Schmidt rotation head"
    checkpoint_file = "graspmf-gs.pt"
    default_config = GraspMFConfig(model=ModelConfig(rotation_head="gs"))


class GraspMFNoSDFSampler(GraspMFSampler):
    """Ablation: trained without the auxiliary SDF loss."""

    name = "graspmf-nosdf"
    variant_of = "graspmf"
    description = "GraspMF ablation: no auxiliary SDF loss"
    checkpoint_file = "graspmf-nosdf.pt"
    default_config = GraspMFConfig(loss=LossConfig(use_sdf=False))


class GraspMFNoSchedSampler(GraspMFSampler):
    """Ablation: lambda_semi = 1 from the first step (no annealing)."""

    name = "graspmf-nosched"
    variant_of = "graspmf"
    description = "GraspMF ablation: constant semigroup weight (no annealing)"
    checkpoint_file = "graspmf-nosched.pt"
    default_config = GraspMFConfig(loss=LossConfig(semi_schedule="constant"))


class GraspMFPlainSampler(GraspMFSampler):
    """The paper's plain backbone: no object frame, SO(3) learnt from augmentation alone."""

    name = "graspmf-plain"
    variant_of = "graspmf"
    description = "GraspMF, the paper's plain backbone (no principal object frame)"
    checkpoint_file = "graspmf-plain.pt"
    default_config = GraspMFConfig(model=ModelConfig(frame="none"))
