"""SE3Dif's energy network E_theta(H, t | cloud), on the shared backbone.

The object code (z, F) is computed once per object (`encode`), as for every method on this
backbone (`methods.common.object_frame`). Every gripper keypoint at pose H (in F when there is
one) and every SDF query point goes through one per-point trunk
    f(x) = trunk([z, emb(x) + emb_t(t), x]);
the energy head reads the keypoint features flattened (Linear -> LayerNorm -> ReLU -> Linear,
SE3Dif's `energy head`), the SDF head reads f at query points. The energy is a scalar per pose:
its gradient with respect to the pose is the (negative) score the sampler follows.
"""

from __future__ import annotations

from torch import Tensor, nn

from grasp_bench.methods.common import (
    MLP,
    SE3DIF_KEYPOINTS,
    KeypointEmbedding,
    TimeEmbedding,
    VNPointEncoder,
)
from grasp_bench.methods.common.keypoint_trunk import trunk_input
from grasp_bench.methods.common.object_frame import context_dim, object_context, pose_into_frame
from grasp_bench.methods.se3dif.config import EnergyModelConfig

__all__ = ["EnergyNet"]


class EnergyNet(nn.Module):
    """Energy over grasp poses with an SDF head.

    Args:
        config: sizes and the backbone mode.
    """

    def __init__(self, config: EnergyModelConfig = EnergyModelConfig()) -> None:
        super().__init__()
        self.config = config
        self.encoder = VNPointEncoder(config.encoder)
        d = config.embed_dim
        self.keypoints = KeypointEmbedding(d, SE3DIF_KEYPOINTS * config.scale)
        self.embed_t = TimeEmbedding(d, config.fourier_dim, config.fourier_scale, seed=0)
        trunk_in = context_dim(config.encoder.out_channels, config.frame) + d + 3
        self.trunk = nn.Sequential(MLP(trunk_in, config.trunk_dims, config.feature_dim), nn.SiLU())
        head_in = self.keypoints.num_keypoints * config.feature_dim
        self.energy_head = nn.Sequential(
            nn.Linear(head_in, config.head_dim), nn.LayerNorm(config.head_dim), nn.ReLU(),
            nn.Linear(config.head_dim, 1),
        )  # fmt: skip
        self.sdf_head = nn.Linear(config.feature_dim, 1)

    def encode(self, cloud: Tensor) -> tuple[Tensor, Tensor | None]:
        """Object code of normalised clouds: (B, N, 3) -> z (B, D_z) and F (B, 3, 3) or None."""
        return object_context(self.encoder(cloud), cloud, self.config.frame)

    def point_features(self, z: Tensor, points: Tensor, t: Tensor) -> Tensor:
        """Per-point features (..., M, F) of points (..., M, 3) at times t (...,); z (..., D_z)."""
        emb = self.keypoints.embed(points) + self.embed_t(t)[..., None, :]
        return self.trunk(trunk_input(z, emb, points))

    def forward(self, z: Tensor, F: Tensor | None, R: Tensor, p: Tensor, t: Tensor) -> Tensor:
        """E_theta(H, t): one network evaluation.

        Args:
            z: (..., D_z) object codes, broadcastable with the batch shape `...`.
            F: (..., 3, 3) object frames broadcastable likewise, or None (plain mode).
            R: (..., 3, 3) rotations; p: (..., 3) translations (normalised frame).
            t: (...,) diffusion times in (0, 1].
        Returns:
            (...,) energies.
        """
        if F is not None:
            R, p = pose_into_frame(F, R, p)
        feats = self.point_features(z, self.keypoints.points(R, p), t)
        return self.energy_head(feats.flatten(-2))[..., 0]

    def sdf(self, z: Tensor, F: Tensor | None, points: Tensor, t: Tensor) -> Tensor:
        """Signed distance at query points (B, S, 3) -> (B, S); z (B, D_z), t (B,)."""
        if F is not None:
            points = points @ F  # rows x^T F = (F^T x)^T
        return self.sdf_head(self.point_features(z, points, t))[..., 0]
