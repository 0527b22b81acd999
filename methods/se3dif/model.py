"""SE3Dif's energy network E_theta(H, t | cloud): the VN encoder of the shared backbone and the
shared keypoint energy (`methods.common.keypoint_energy`).

The object code (z, F) is computed once per object (`encode`), as for every method on this
backbone (`methods.common.object_frame`); `forward` is one energy evaluation.
"""

from __future__ import annotations

from torch import Tensor, nn

from grasp_bench.methods.api import KeypointEnergy, VNPointEncoder, context_dim, object_context
from grasp_bench.methods.se3dif.config import EnergyModelConfig

__all__ = ["EnergyNet"]


class EnergyNet(KeypointEnergy):
    """Energy over grasp poses with an SDF head, conditioned on the VN object code.

    Args:
        config: sizes and the backbone mode.
    """

    def __init__(self, config: EnergyModelConfig = EnergyModelConfig()) -> None:
        nn.Module.__init__(self)
        self.config = config
        self.encoder = VNPointEncoder(config.encoder)
        self.build_energy_layers(context_dim(config.encoder.out_channels, config.frame), config.scale,
                                 config.embed_dim, config.fourier_dim, config.fourier_scale, config.trunk_dims,
                                 config.feature_dim, config.head_dim)  # fmt: skip

    def encode(self, cloud: Tensor) -> tuple[Tensor, Tensor | None]:
        """Object code of normalised clouds: (B, N, 3) -> z (B, D_z) and F (B, 3, 3) or None."""
        return object_context(self.encoder(cloud), cloud, self.config.frame)
