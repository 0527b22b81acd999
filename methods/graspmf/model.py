"""GraspMF network: the endpoint predictor X_theta(H, s, t) -> H1_hat, conditioned on a cloud.

Everything is in the normalised frame (see `frame`). The object code (z, F) is computed once per
object (`encode`): z is the VN descriptor with the cloud's shape moments (`object_frame`), F the
object frame of the "principal" backbone mode (None in the paper's plain mode). `forward` is one
network evaluation. Inside, every gripper keypoint at pose H (expressed in F when there is one)
and every SDF query point goes through the same per-point trunk
    f(x) = trunk([z, emb(x) + emb_s(s) + emb_t(t), x]),
the pose head reads the keypoint features flattened, and the SDF head reads f at query points;
the predicted endpoint is mapped back out of F.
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
    gram_schmidt_6d,
    object_context,
    pose_into_frame,
    pose_out_of_frame,
    project_to_so3,
    trunk_input,
)
from grasp_bench.methods.graspmf.config import ModelConfig

__all__ = ["GraspMFNet"]

_ROTATION_DIMS = {"svd": 9, "gs": 6}


class GraspMFNet(nn.Module):
    """Endpoint predictor with an SDF head.

    Args:
        config: sizes and the rotation head.
    """

    def __init__(self, config: ModelConfig = ModelConfig()) -> None:
        super().__init__()
        self.config = config
        self.encoder = VNPointEncoder(config.encoder)
        d = config.embed_dim
        self.keypoints = KeypointEmbedding(d, SE3DIF_KEYPOINTS * config.scale)
        self.embed_s = TimeEmbedding(d, config.fourier_dim, config.fourier_scale, seed=0)
        self.embed_t = TimeEmbedding(d, config.fourier_dim, config.fourier_scale, seed=1)
        trunk_in = context_dim(config.encoder.out_channels, config.frame) + d + 3
        self.trunk = nn.Sequential(MLP(trunk_in, config.trunk_dims, config.feature_dim), nn.SiLU())
        head_in = self.keypoints.num_keypoints * config.feature_dim
        self.pose_head = MLP(head_in, config.head_dims, _ROTATION_DIMS[config.rotation_head] + 3)
        self.sdf_head = nn.Linear(config.feature_dim, 1)

    def encode(self, cloud: Tensor) -> tuple[Tensor, Tensor | None]:
        """Object code of normalised clouds.

        Args:
            cloud: (B, N, 3), re-centred.
        Returns:
            z (B, D_z) and the object frame F (B, 3, 3), or None in the plain mode.
        """
        return object_context(self.encoder(cloud), cloud, self.config.frame)

    def point_features(self, z: Tensor, points: Tensor, s: Tensor, t: Tensor) -> Tensor:
        """The intermediate per-point feature shared by both heads.

        Args:
            z: (..., D_z), broadcastable with the batch shape `...`.
            points: (..., M, 3).
            s, t: (...,).
        Returns:
            (..., M, F).
        """
        emb = self.keypoints.embed(points) + (self.embed_s(s) + self.embed_t(t))[..., None, :]
        return self.trunk(trunk_input(z, emb, points))

    def forward(
        self, z: Tensor, F: Tensor | None, R: Tensor, p: Tensor, s: Tensor, t: Tensor
    ) -> tuple[Tensor, Tensor]:
        """One evaluation of X_theta(H, s, t) (eq. x1_pred).

        Args:
            z: (..., D_z) descriptors, broadcastable with the batch shape `...`.
            F: (..., 3, 3) object frames broadcastable likewise, or None (plain mode).
            R: (..., 3, 3) current rotations.
            p: (..., 3) current translations (normalised frame).
            s, t: (...,) times with s <= t.
        Returns:
            R1_hat (..., 3, 3) in SO(3) and p1_hat (..., 3).
        """
        if F is not None:  # the pose in the object frame
            R, p = pose_into_frame(F, R, p)
        feats = self.point_features(z, self.keypoints.points(R, p), s, t)
        out = self.pose_head(feats.flatten(-2))
        rot, p1_hat = out[..., :-3], out[..., -3:]
        if self.config.rotation_head == "svd":
            R1_hat = project_to_so3(rot.unflatten(-1, (3, 3)))
        else:
            R1_hat = gram_schmidt_6d(rot)
        if F is not None:  # back to the data frame
            R1_hat, p1_hat = pose_out_of_frame(F, R1_hat, p1_hat)
        return R1_hat, p1_hat

    def sdf(self, z: Tensor, F: Tensor | None, points: Tensor, s: Tensor, t: Tensor) -> Tensor:
        """Signed distance predicted from the intermediate feature at query points.

        Args:
            z: (B, D_z).
            F: (B, 3, 3) object frames, or None.
            points: (B, S, 3) normalised query points.
            s, t: (B,) times fed to the trunk (the SDF does not depend on them at the optimum).
        Returns:
            (B, S).
        """
        if F is not None:
            points = points @ F  # rows x^T F = (F^T x)^T
        return self.sdf_head(self.point_features(z, points, s, t))[..., 0]
