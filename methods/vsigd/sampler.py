"""The `vsigd` sampler on the shared `TorchSampler` base."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import torch

from grasp_bench.bench.interface import ObjectObservation
from grasp_bench.methods.common.frame import ObjectCode, network_cloud, poses_in_metres
from grasp_bench.methods.common.langevin import annealed_langevin
from grasp_bench.methods.common.se3 import sample_prior
from grasp_bench.methods.common.torch_sampler import TorchSampler
from grasp_bench.methods.vsigd.config import VSIGDConfig
from grasp_bench.methods.vsigd.loss import VSIGDLoss
from grasp_bench.methods.vsigd.model import VSIGDNet

__all__ = ["VSIGDSampler"]

_TEST_SIZES = dict(num_points=256, point_dims=(16, 32), latent_dim=8, decoder_dims=(32,), embed_dim=16,
                   fourier_dim=8, trunk_dims=(32,), feature_dim=4, head_dim=32)  # fmt: skip


class VSIGDSampler(TorchSampler):
    """VSIGD: a pretrained shape latent conditions an energy over grasps, sampled by annealed
    Langevin dynamics (2 energy gradients per step)."""

    name: ClassVar[str] = "vsigd"
    description: ClassVar[str] = "VSIGD: shape-VAE latent + score-based grasp diffusion (annealed Langevin)"
    native_T: ClassVar[int] = 70
    nfe_per_step: ClassVar[int] = 2
    needs_grad: ClassVar[bool] = True
    checkpoint_file: ClassVar[str | None] = "vsigd.pt"
    report_budgets: ClassVar[tuple[int, ...]] = (1, 5)
    default_config: ClassVar[VSIGDConfig] = VSIGDConfig()
    config: VSIGDConfig
    net: VSIGDNet

    @classmethod
    def build_network(cls, config: VSIGDConfig) -> VSIGDNet:
        return VSIGDNet(config)

    @classmethod
    def build_loss(cls, config: VSIGDConfig) -> VSIGDLoss:
        """Shape pretraining, then denoising score matching of the grasp energy."""
        return VSIGDLoss(config)

    @classmethod
    def test_config(cls) -> VSIGDConfig:
        return cls.default_config.with_changes(**_TEST_SIZES)

    def expected_nfe(self, T: int) -> int:
        langevin = self.config.langevin
        return T * langevin.inner_steps + langevin.fit_steps

    def encode(self, observation: ObjectObservation) -> ObjectCode:
        """Resamples the cloud to `num_points`, re-centres it and infers its shape latent once."""
        shape = self.config.shape
        cloud, centroid = network_cloud(observation.cloud, shape.num_points, shape.scale, self.device)
        with torch.no_grad():
            code = self.net.encode(cloud)
        return ObjectCode(observation.object_id, code.mean[0], None if code.frame is None else code.frame[0], centroid)

    def _sample(self, encoding: ObjectCode, n: int, T: int, seed: int) -> np.ndarray:
        """Prior draw (seeded) -> annealed Langevin -> poses in the object frame, (n, 4, 4)."""
        generator = torch.Generator().manual_seed(seed)
        R0, p0 = sample_prior(n, generator=generator)
        R, p = annealed_langevin(
            lambda R, p, t: self.net(encoding.z, encoding.frame, R, p, t),
            R0.to(self.device), p0.to(self.device), T, self.config.langevin, generator,
        )  # fmt: skip
        return poses_in_metres(R, p, encoding.centroid, self.config.shape.scale)
