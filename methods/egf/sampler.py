"""The `egf` sampler (EquiGraspFlow) on the shared `TorchSampler` base.

NFE: RKMK4 evaluates the field at 4 stages per step; with guidance (w != 1, the default w = 2)
each stage evaluates the network twice, conditionally and with z = 0, and both calls are counted
(as the public code evaluates both), so a step costs 8 NFE and the native T = 20 costs 160.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import torch
from torch import Tensor

from grasp_bench.methods.api import (
    ObjectCode,
    ObjectObservation,
    TorchSampler,
    network_cloud,
    poses_in_metres,
    principal_frame,
    sample_prior,
)
from grasp_bench.methods.egf.config import EGFConfig, EGFModelConfig
from grasp_bench.methods.egf.loss import FlowMatchingLoss
from grasp_bench.methods.egf.model import EGFNet
from grasp_bench.methods.egf.rkmk import rkmk4

__all__ = ["EGFSampler", "STAGES_PER_STEP"]

STAGES_PER_STEP = 4  # field evaluations of one RKMK4 step

# Sizes of the untrained network that `for_tests` builds (fast on a CPU).
_TEST_SIZES = dict(num_points=256, k=8, encoder_dims=(8, 8), code_channels=8, field_dims=(16, 16),
                   invariant_dims=(16,), embed_dim=8, fourier_dim=4)


class EGFSampler(TorchSampler):
    """EquiGraspFlow: equivariant flow matching on SO(3) x R^3, RKMK4 with classifier-free guidance."""

    name: ClassVar[str] = "egf"
    description: ClassVar[str] = "EquiGraspFlow: SE(3)-equivariant VN flow matching, RKMK4, guidance w=2"
    native_T: ClassVar[int] = 20
    nfe_per_step: ClassVar[int] = 2 * STAGES_PER_STEP
    checkpoint_file: ClassVar[str | None] = "egf.pt"
    report_budgets: ClassVar[tuple[int, ...]] = (1, 5)
    default_config: ClassVar[EGFConfig] = EGFConfig(model=EGFModelConfig(keep_size=True))
    config: EGFConfig
    net: EGFNet

    @classmethod
    def build_network(cls, config: EGFConfig) -> EGFNet:
        return EGFNet(config.model)

    @classmethod
    def build_loss(cls, config: EGFConfig) -> FlowMatchingLoss:
        """Geodesic flow matching with guidance dropout."""
        return FlowMatchingLoss(config)

    @classmethod
    def test_config(cls) -> EGFConfig:
        return cls.default_config.with_changes(**_TEST_SIZES)

    def expected_nfe(self, T: int) -> int:
        return T * STAGES_PER_STEP * (2 if self.config.flow.guided else 1)

    def encode(self, observation: ObjectObservation) -> ObjectCode:
        """Resamples the cloud to `num_points`, re-centres it, runs the encoder once and keeps the
        cloud's principal frame (where the prior is drawn). z is (3, C_z)."""
        model = self.config.model
        cloud, centroid = network_cloud(observation.cloud, model.num_points, model.scale, self.device)
        with torch.no_grad():
            z = self.net.encode(cloud)
        return ObjectCode(observation.object_id, z[0], principal_frame(cloud)[0], centroid)

    def velocity(self, z: Tensor, R: Tensor, p: Tensor, t: Tensor) -> tuple[Tensor, Tensor]:
        """The guided field (1 - w) f(0) + w f(z): two counted evaluations, one when w = 1."""
        w = self.config.flow.guidance
        omega, v = self.net(z, R, p, t)
        if not self.config.flow.guided:
            return omega, v
        omega0, v0 = self.net(torch.zeros_like(z), R, p, t)
        return (1.0 - w) * omega0 + w * omega, (1.0 - w) * v0 + w * v

    def _sample(self, encoding: ObjectCode, n: int, T: int, seed: int) -> np.ndarray:
        """Prior draw (seeded, in the principal frame) -> T RKMK4 steps -> poses (n, 4, 4)."""
        generator = torch.Generator().manual_seed(seed)
        R0, p0 = sample_prior(n, generator=generator, translation_std=self.config.flow.prior_translation_std)
        F = encoding.frame.to(R0)
        R0, p0 = F @ R0, p0 @ F.T  # the same distribution, rotating with the cloud
        with torch.no_grad():
            R, p = rkmk4(lambda R, p, t: self.velocity(encoding.z, R, p, t), R0.to(self.device),
                         p0.to(self.device), T)  # fmt: skip
        return poses_in_metres(R, p, encoding.centroid, self.config.model.scale)
