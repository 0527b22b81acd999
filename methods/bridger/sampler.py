"""The `bridger` sampler (BRIDGER) on the shared `TorchSampler` base.

NFE: one network evaluation per step gives all three heads (velocity, score, drift share one
trunk), so a step costs 1 NFE whatever the integrator; the native T = 40 (the public
`generate_pcl_si.py`) costs 40. The `bridger-cvae` variant draws its source from a learned CVAE:
one decoder pass per call, outside the T steps, like the encoder (in the latency, not in the NFE).
The `bridger-flat` sampling variant reads `bridger.pt` and drops the public score-weight ramp.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import torch

from grasp_bench.methods.api import (
    BACKBONE_TEST_SIZES,
    ObjectCode,
    ObjectObservation,
    TorchSampler,
    encode_object,
    pose_out_of_frame,
    poses_in_metres,
    so3_exp,
)
from grasp_bench.methods.bridger.config import BridgerConfig, BridgerCVAEConfig
from grasp_bench.methods.bridger.integrator import integrate
from grasp_bench.methods.bridger.loss import InterpolantLoss
from grasp_bench.methods.bridger.model import BridgerNet
from grasp_bench.methods.bridger.source import cloud_radius, sample_source

__all__ = ["BridgerCode", "BridgerSampler", "BridgerCVAESampler", "BridgerFlatSampler"]

# Sizes of the untrained network that `for_tests` builds (fast on a CPU).
_TEST_SIZES = dict(BACKBONE_TEST_SIZES, head_dim=32)


@dataclass(frozen=True)
class BridgerCode(ObjectCode):
    """`ObjectCode` plus the cloud's radius r_max (normalised units), which the heuristic source reads."""

    radius: float = 0.0


class BridgerSampler(TorchSampler):
    """BRIDGER: stochastic interpolant from a heuristic source, the public SDE sampler (1 NFE per step)."""

    name: ClassVar[str] = "bridger"
    description: ClassVar[str] = "BRIDGER: stochastic interpolant from a heuristic source, SDE sampler"
    native_T: ClassVar[int] = 40
    nfe_per_step: ClassVar[int] = 1
    checkpoint_file: ClassVar[str | None] = "bridger.pt"
    report_budgets: ClassVar[tuple[int, ...]] = (1, 5)
    default_config: ClassVar[BridgerConfig] = BridgerConfig()
    config: BridgerConfig
    net: BridgerNet

    @classmethod
    def build_network(cls, config: BridgerConfig) -> BridgerNet:
        """The network, with the CVAE source's module when the config has one."""
        return BridgerNet(config.model, getattr(config, "cvae", None))

    @classmethod
    def build_loss(cls, config: BridgerConfig) -> InterpolantLoss:
        """The velocity, score and drift losses (+ the SDF term)."""
        return InterpolantLoss(config)

    @classmethod
    def test_config(cls) -> BridgerConfig:
        sizes = dict(_TEST_SIZES)
        if hasattr(cls.default_config, "cvae"):
            sizes.update(latent_dim=4, hidden_dim=32)
        return cls.default_config.with_changes(**sizes)

    def encode(self, observation: ObjectObservation) -> BridgerCode:
        """Resamples the cloud to `num_points`, re-centres it, runs the encoder once, keeps r_max."""
        model = self.config.model
        code, cloud = encode_object(self.net, observation.object_id, observation.cloud, model.num_points,
                                    model.scale, self.device)  # fmt: skip
        return BridgerCode(code.object_id, code.z, code.frame, code.centroid, float(cloud_radius(cloud)[0]))

    def _sample(self, encoding: BridgerCode, n: int, T: int, seed: int) -> np.ndarray:
        """Source draw (seeded, object frame) -> T integrator steps -> poses (n, 4, 4)."""
        generator = torch.Generator().manual_seed(seed)
        interpolant = self.config.interpolant
        radius = torch.tensor([encoding.radius], dtype=torch.float32)
        with torch.no_grad():
            if interpolant.source == "cvae":
                code = encoding.z.reshape(1, -1).to(self.device)
                x0 = self.net.source_model.sample(code, n, generator)[0]
            else:
                x0 = sample_source(interpolant.source, radius, n, interpolant.source_margin, generator)[0]
            x = integrate(lambda x, t: self.net(encoding.z, x, t), x0.to(self.device), T, self.config.integrator,
                          interpolant, generator)  # fmt: skip
        R, p = so3_exp(x[:, 3:]), x[:, :3]
        if encoding.frame is not None:
            R, p = pose_out_of_frame(encoding.frame, R, p)
        return poses_in_metres(R, p, encoding.centroid, self.config.model.scale)


class BridgerCVAESampler(BridgerSampler):
    """BRIDGER from the learned CVAE source instead of the heuristic one (the public `cvae` prior)."""

    name = "bridger-cvae"
    variant_of = "bridger"
    description = "BRIDGER variant: stochastic interpolant from a learned CVAE source"
    checkpoint_file = "bridger-cvae.pt"
    default_config = BridgerCVAEConfig()


class BridgerFlatSampler(BridgerSampler):
    """BRIDGER's weights sampled with a flat score weight (5 at every step) instead of the public
    ramp 5 x (5 -> 1). A sampling variant, a diagnosis of the public sampler at small T: with the
    ramp, T = 2 takes its one real step at t = 0.5 with weight 5 x 3 over dt = 0.5 and overshoots,
    and the last step (t = 0.999, where the power-3 velocity and the noise vanish) cannot undo it.
    Same NFE as `bridger`; it reads `bridger.pt` and trains nothing."""

    name: ClassVar[str] = "bridger-flat"
    variant_of: ClassVar[str | None] = "bridger"
    weights_of: ClassVar[str | None] = "bridger"
    description: ClassVar[str] = "BRIDGER sampled with a flat score weight (no public 5 -> 1 ramp)"
    sampling_changes: ClassVar[dict[str, tuple[float, float]]] = {"score_ramp": (1.0, 1.0)}
