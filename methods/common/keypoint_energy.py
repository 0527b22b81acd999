"""An energy over grasp poses read from gripper keypoints, for the score-based methods.

E(H, t | z) = head(flatten_k f(x_k)), with the per-point trunk f(x) = trunk([z, emb(x) + emb_t(t), x])
run on the gripper keypoints x_k at pose H (expressed in the object frame F when there is one),
and the head SE3Dif's Linear -> LayerNorm -> ReLU -> Linear. The same trunk read at SDF query points
gives the auxiliary SDF. The object code z is whatever the method conditions on (SE3Dif: the VN
descriptor; VSIGD: a shape latent); the gradient of E with respect to the pose is the negative
score a Langevin sampler follows.
"""

from __future__ import annotations

from collections.abc import Sequence

from torch import Tensor, nn

from grasp_bench.methods.common.gripper_keypoints import SE3DIF_KEYPOINTS, KeypointEmbedding
from grasp_bench.methods.common.keypoint_trunk import trunk_input
from grasp_bench.methods.common.mlp import MLP
from grasp_bench.methods.common.object_frame import pose_into_frame
from grasp_bench.methods.common.time_embedding import TimeEmbedding

__all__ = ["KeypointEnergy"]


class KeypointEnergy(nn.Module):
    """Energy and SDF heads on a keypoint trunk (see the module docstring).

    Subclasses that own an encoder may call `nn.Module.__init__` themselves, register it, then
    `build_energy_layers` (so their parameters keep a flat, stable naming).

    Args:
        code_dim: length D_z of the object code.
        scale: the normalised frame's scale (keypoints are stored in metres).
        embed_dim, fourier_dim, fourier_scale: keypoint and time embedding sizes.
        trunk_dims: hidden sizes of the per-point MLP; feature_dim: its output F.
        head_dim: hidden size of the energy head.
        with_sdf: build the SDF head on the trunk (a method with its own shape model leaves it out).
    """

    def __init__(self, code_dim: int, scale: float, embed_dim: int, fourier_dim: int, fourier_scale: float,
                 trunk_dims: Sequence[int], feature_dim: int, head_dim: int, with_sdf: bool = True) -> None:  # fmt: skip
        super().__init__()
        self.build_energy_layers(code_dim, scale, embed_dim, fourier_dim, fourier_scale, trunk_dims, feature_dim,
                                 head_dim, with_sdf)  # fmt: skip

    def build_energy_layers(self, code_dim: int, scale: float, embed_dim: int, fourier_dim: int,
                            fourier_scale: float, trunk_dims: Sequence[int], feature_dim: int,
                            head_dim: int, with_sdf: bool = True) -> None:  # fmt: skip
        """Registers keypoints, embed_t, trunk, energy_head and (`with_sdf`) sdf_head, in this order."""
        self.keypoints = KeypointEmbedding(embed_dim, SE3DIF_KEYPOINTS * scale)
        self.embed_t = TimeEmbedding(embed_dim, fourier_dim, fourier_scale, seed=0)
        self.trunk = nn.Sequential(MLP(code_dim + embed_dim + 3, trunk_dims, feature_dim), nn.SiLU())
        head_in = self.keypoints.num_keypoints * feature_dim
        self.energy_head = nn.Sequential(
            nn.Linear(head_in, head_dim), nn.LayerNorm(head_dim), nn.ReLU(), nn.Linear(head_dim, 1)
        )
        self.sdf_head = nn.Linear(feature_dim, 1) if with_sdf else None

    def point_features(self, z: Tensor, points: Tensor, t: Tensor) -> Tensor:
        """Per-point features (..., M, F) of points (..., M, 3) at times t (...,); z (..., D_z)."""
        emb = self.keypoints.embed(points) + self.embed_t(t)[..., None, :]
        return self.trunk(trunk_input(z, emb, points))

    def forward(self, z: Tensor, F: Tensor | None, R: Tensor, p: Tensor, t: Tensor) -> Tensor:
        """E(H, t): one network evaluation.

        Args:
            z: (..., D_z) object codes, broadcastable with the batch shape `...`.
            F: (..., 3, 3) object frames broadcastable likewise, or None (no object frame).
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
        if self.sdf_head is None:
            raise RuntimeError("this energy was built without an SDF head")
        if F is not None:
            points = points @ F  # rows x^T F = (F^T x)^T
        return self.sdf_head(self.point_features(z, points, t))[..., 0]
