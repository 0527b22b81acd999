"""The `se3dif` sampler (SE(3)-DiffusionFields) on the shared `TorchSampler` base."""

from __future__ import annotations

from typing import ClassVar


from grasp_bench.methods.api import (
    BACKBONE_TEST_SIZES,
    PUBLIC_FIT_STEPS,
    LangevinSampler,
    ObjectCode,
    ObjectObservation,
    encode_object,
)
from grasp_bench.methods.se3dif.config import SE3DifConfig
from grasp_bench.methods.se3dif.loss import DenoisingLoss
from grasp_bench.methods.se3dif.model import EnergyNet

__all__ = ["SE3DifSampler", "SE3DifFitSampler"]

# Sizes of the untrained network that `for_tests` builds (fast on a CPU).
_TEST_SIZES = dict(BACKBONE_TEST_SIZES, head_dim=32)


class SE3DifSampler(LangevinSampler):
    """SE3Dif: an energy field over grasps, sampled by annealed Langevin dynamics (2 energy
    gradients per step)."""

    name: ClassVar[str] = "se3dif"
    description: ClassVar[str] = "SE3Dif: grasp energy field, denoising score matching, annealed Langevin"
    checkpoint_file: ClassVar[str | None] = "se3dif.pt"
    default_config: ClassVar[SE3DifConfig] = SE3DifConfig()
    config: SE3DifConfig
    net: EnergyNet

    @classmethod
    def build_network(cls, config: SE3DifConfig) -> EnergyNet:
        return EnergyNet(config.model)

    @classmethod
    def build_loss(cls, config: SE3DifConfig) -> DenoisingLoss:
        """Denoising score matching (+ the SDF term)."""
        return DenoisingLoss(config)

    @classmethod
    def test_config(cls) -> SE3DifConfig:
        return cls.default_config.with_changes(**_TEST_SIZES)

    @property
    def frame_scale(self) -> float:
        return self.config.model.scale

    def encode(self, observation: ObjectObservation) -> ObjectCode:
        """Resamples the cloud to `num_points`, re-centres it and runs the encoder once."""
        model = self.config.model
        return encode_object(self.net, observation.object_id, observation.cloud, model.num_points, model.scale,
                             self.device)[0]  # fmt: skip


class SE3DifFitSampler(SE3DifSampler):
    """SE3Dif's weights sampled as its public scripts do: the annealed Langevin run, then 50
    noise-free fitting steps (`T_fit = 50`; 190 NFE at T = 70). A sampling variant: it reads
    `se3dif.pt` and trains nothing of its own."""

    name: ClassVar[str] = "se3dif-fit"
    variant_of: ClassVar[str | None] = "se3dif"
    weights_of: ClassVar[str | None] = "se3dif"
    main_row: ClassVar[bool] = True  # the public script's sampler: a row of the main table
    description: ClassVar[str] = "SE3Dif sampled with the public 50 noise-free fitting steps after Langevin"
    sampling_changes: ClassVar[dict[str, int]] = {"fit_steps": PUBLIC_FIT_STEPS}
