"""VSIGD's networks: a variational shape auto-encoder and a grasp energy on its latent.

Shape stage: a PointNet encoder (shared per-point MLP, max-pool, linear map) gives the mean and
log-variance of a Gaussian latent q(z | cloud); an MLP decodes the signed distance at a query point
from [x, z]. Grasp stage: the shared keypoint energy (`methods.common.keypoint_energy`)
conditioned on the latent mean. In the "principal" mode the cloud, the SDF queries and the grasps
are all read in the cloud's principal frame F, so the latent is rotation-invariant.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from grasp_bench.methods.api import MLP, KeypointEnergy, principal_frame
from grasp_bench.methods.vsigd.config import VSIGDConfig

__all__ = ["ShapeCode", "VSIGDNet"]


class ShapeCode(tuple):
    """(mean (B, L), log-variance (B, L), frame (B, 3, 3) or None): what `encode` returns."""

    @property
    def mean(self) -> Tensor:
        return self[0]

    @property
    def logvar(self) -> Tensor:
        return self[1]

    @property
    def frame(self) -> Tensor | None:
        return self[2]


class VSIGDNet(KeypointEnergy):
    """Shape VAE + grasp energy.

    Args:
        config: the variant.
    """

    def __init__(self, config: VSIGDConfig = VSIGDConfig()) -> None:
        nn.Module.__init__(self)
        self.config = config
        shape, sizes = config.shape, config.energy
        self.point_mlp = MLP(3, shape.point_dims[:-1], shape.point_dims[-1], activation=nn.ReLU)
        self.latent = nn.Linear(shape.point_dims[-1], 2 * shape.latent_dim)
        self.sdf_decoder = MLP(3 + shape.latent_dim, shape.decoder_dims, 1, activation=nn.ReLU)
        self.build_energy_layers(shape.latent_dim, shape.scale, sizes.embed_dim, sizes.fourier_dim,
                                 sizes.fourier_scale, sizes.trunk_dims, sizes.feature_dim, sizes.head_dim,
                                 with_sdf=False)  # fmt: skip

    def encode(self, cloud: Tensor) -> ShapeCode:
        """q(z | cloud) of normalised clouds (B, N, 3), in the principal frame when configured."""
        F = principal_frame(cloud) if self.config.shape.frame == "principal" else None
        local = cloud if F is None else cloud @ F  # rows x^T F = (F^T x)^T
        feats = self.point_mlp(local).amax(dim=-2)  # (B, D): PointNet max-pool
        mean, logvar = self.latent(feats).chunk(2, dim=-1)
        return ShapeCode((mean, logvar.clamp(-20.0, 5.0), F))

    def decode_sdf(self, z: Tensor, F: Tensor | None, points: Tensor) -> Tensor:
        """Signed distance (B, S) at normalised query points (B, S, 3) for latents z (B, L)."""
        local = points if F is None else points @ F
        z = z[..., None, :].expand(*local.shape[:-1], z.shape[-1])
        return self.sdf_decoder(torch.cat((local, z), dim=-1))[..., 0]
