"""The `vsigd` sampler on the shared `TorchSampler` base."""

from __future__ import annotations

from typing import ClassVar

import torch

from grasp_bench.methods.api import (
    PUBLIC_FIT_STEPS,
    LangevinSampler,
    ObjectCode,
    ObjectObservation,
    network_cloud,
)
from grasp_bench.methods.vsigd.config import VSIGDConfig
from grasp_bench.methods.vsigd.loss import VSIGDLoss
from grasp_bench.methods.vsigd.model import VSIGDNet

__all__ = ["VSIGDSampler", "VSIGDFitSampler"]

_TEST_SIZES = dict(num_points=256, point_dims=(16, 32), latent_dim=8, decoder_dims=(32,), embed_dim=16,
                   fourier_dim=8, trunk_dims=(32,), feature_dim=4, head_dim=32)  # fmt: skip


class VSIGDSampler(LangevinSampler):
    """VSIGD: a pretrained shape latent conditions an energy over grasps, sampled by annealed
    Langevin dynamics (2 energy gradients per step)."""

    name: ClassVar[str] = "vsigd"
    description: ClassVar[str] = "VSIGD: shape-VAE latent + score-based grasp diffusion (annealed Langevin)"
    checkpoint_file: ClassVar[str | None] = "vsigd.pt"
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

    @property
    def frame_scale(self) -> float:
        return self.config.shape.scale

    def encode(self, observation: ObjectObservation) -> ObjectCode:
        """Resamples the cloud to `num_points`, re-centres it and infers its shape latent once."""
        shape = self.config.shape
        cloud, centroid = network_cloud(observation.cloud, shape.num_points, shape.scale, self.device)
        with torch.no_grad():
            code = self.net.encode(cloud)
        return ObjectCode(observation.object_id, code.mean[0], None if code.frame is None else code.frame[0], centroid)


class VSIGDFitSampler(VSIGDSampler):
    """VSIGD's weights sampled with SE3Dif's public fitting steps: the annealed Langevin run,
    then 50 noise-free steps (190 NFE at T = 70). A sampling variant: it reads `vsigd.pt` and
    trains nothing of its own."""

    name: ClassVar[str] = "vsigd-fit"
    variant_of: ClassVar[str | None] = "vsigd"
    weights_of: ClassVar[str | None] = "vsigd"
    main_row: ClassVar[bool] = True  # the public script's sampler: a row of the main table
    description: ClassVar[str] = "VSIGD sampled with SE3Dif's public 50 noise-free fitting steps after Langevin"
    sampling_changes: ClassVar[dict[str, int]] = {"fit_steps": PUBLIC_FIT_STEPS}
