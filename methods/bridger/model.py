"""BRIDGER's network on the shared backbone: one trunk, three heads (velocity, score, drift).

The object code (z, F) is computed once per object (`encode`, `methods.common.object_frame`). A grasp
enters as its 6-D coordinates x = [p, log R] in the object frame; the gripper keypoints at
(Exp(log R), p) go through the per-point trunk f(k) = trunk([z, emb(k) + emb_t(t), k]) (as in
graspmf and se3dif), the keypoint features are flattened, and each head Linear -> LayerNorm ->
ReLU -> Linear maps them to a 6-vector. One `forward` evaluates all three heads (one NFE). The
trunk read at SDF query points gives the auxiliary SDF. With the learned source (`bridger-cvae`)
the network also holds that source's CVAE (`source_model`, `methods.bridger.cvae`).
"""

from __future__ import annotations

from torch import Tensor, nn

from grasp_bench.methods.api import (
    MLP,
    SE3DIF_KEYPOINTS,
    KeypointEmbedding,
    TimeEmbedding,
    VNPointEncoder,
    context_dim,
    object_context,
    so3_exp,
    trunk_input,
)
from grasp_bench.methods.bridger.config import BridgerModelConfig, CVAESourceConfig
from grasp_bench.methods.bridger.cvae import GraspCVAE

__all__ = ["BridgerNet", "HEADS"]

HEADS = ("velocity", "score", "drift")


def _head(in_dim: int, hidden: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(in_dim, hidden), nn.LayerNorm(hidden), nn.ReLU(), nn.Linear(hidden, 6))


class BridgerNet(nn.Module):
    """Velocity, score and drift heads with an SDF head, conditioned on the VN object code.

    Args:
        config: sizes and the backbone mode.
        cvae: the learned source's sizes, or None (the heuristic and Gaussian sources need no
            network; the shipped `bridger` has none).
    """

    def __init__(self, config: BridgerModelConfig = BridgerModelConfig(), cvae: CVAESourceConfig | None = None) -> None:
        super().__init__()
        self.config = config
        d = config.embed_dim
        self.encoder = VNPointEncoder(config.encoder)
        self.keypoints = KeypointEmbedding(d, SE3DIF_KEYPOINTS * config.scale)
        self.embed_t = TimeEmbedding(d, config.fourier_dim, config.fourier_scale, seed=0)
        trunk_in = context_dim(config.encoder.out_channels, config.frame) + d + 3
        self.trunk = nn.Sequential(MLP(trunk_in, config.trunk_dims, config.feature_dim), nn.SiLU())
        head_in = self.keypoints.num_keypoints * config.feature_dim
        self.heads = nn.ModuleDict({name: _head(head_in, config.head_dim) for name in HEADS})
        self.sdf_head = nn.Linear(config.feature_dim, 1)
        code_dim = context_dim(config.encoder.out_channels, config.frame)
        self.source_model = None if cvae is None else GraspCVAE(code_dim, cvae)

    def encode(self, cloud: Tensor) -> tuple[Tensor, Tensor | None]:
        """Object code of normalised clouds: (B, N, 3) -> z (B, D_z) and F (B, 3, 3) or None."""
        return object_context(self.encoder(cloud), cloud, self.config.frame)

    def point_features(self, z: Tensor, points: Tensor, t: Tensor) -> Tensor:
        """Per-point features (..., M, F) of points (..., M, 3) at times t (...,); z (..., D_z)."""
        emb = self.keypoints.embed(points) + self.embed_t(t)[..., None, :]
        return self.trunk(trunk_input(z, emb, points))

    def forward(self, z: Tensor, x: Tensor, t: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """One network evaluation.

        Args:
            z: (..., D_z) object codes, broadcastable with the batch shape `...`.
            x: (..., 6) grasp coordinates [p, log R] in the object frame (normalised units).
            t: (...,) interpolant times.
        Returns:
            velocity, score and drift, each (..., 6).
        """
        points = self.keypoints.points(so3_exp(x[..., 3:]), x[..., :3])
        feats = self.point_features(z, points, t).flatten(-2)
        v, s, b = (self.heads[name](feats) for name in HEADS)
        return v, s, b

    def sdf(self, z: Tensor, F: Tensor | None, points: Tensor, t: Tensor) -> Tensor:
        """Signed distance at query points (B, S, 3) -> (B, S); z (B, D_z), F (B, 3, 3) or None, t (B,)."""
        if F is not None:
            points = points @ F  # rows x^T F = (F^T x)^T
        return self.sdf_head(self.point_features(z, points, t))[..., 0]
