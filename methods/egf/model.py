"""EquiGraspFlow's network: the VN-DGCNN object code and the VN-MLP velocity field.

The field reads a pose (R, p) as four vectors, the columns of R and p, beside the C_z vectors of
the object code z; it adds the scalar lift t * VNLinear(all -> 1) (the public time input), and
runs VNLinear + VN leaky ReLU layers (features h, H vectors) and a final VNLinear to 2 vectors:
the spatial angular velocity omega_s and the linear velocity v (the public field).

Beside it, an invariant head (not in the public code): the VN inner products of the pose's
rotation columns with the features, the object code and p, R^T [h, z, p] (3 (H + C_z + 1)
numbers), together with a time embedding, feed an MLP whose 6 outputs (a, b) are coefficients in
the pose's frame; R a and R b are added to omega_s and v. Its last layer starts at zero, so the
untrained field is the public one. In the one-object overfit test (300 steps, native T) the public
path alone left the rotations where the prior has them (38.1 deg against the prior's 35.2 deg,
centres 6.9 cm against 16.9 cm); with the head: 9.9 deg and 2.9 cm. The VN path sees time only
through one scaled vector and forms products of invariants and vectors only through its
nonlinearity.

Every part commutes with rotations: rotating the object and the pose by Q rotates both outputs by
Q (SE(3)-equivariance, translations handled by re-centring on the cloud centroid), as R^T [h, z, p] is
invariant and R a rotates with R. The unconditional field of classifier-free guidance
is the same network with z = 0.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from grasp_bench.methods.api import MLP, TimeEmbedding, VNLinear, VNLinearLeakyReLU
from grasp_bench.methods.egf.config import EGFModelConfig
from grasp_bench.methods.egf.encoder import VNDGCNN

__all__ = ["VNVelocityField", "EGFNet"]

_EPS = 1e-24  # on a mean square of order 1e-8


class VNVelocityField(nn.Module):
    """omega_s, v = f(z, R, p, t), equivariant in (z, R, p).

    Args:
        code_channels: C_z.
        dims: hidden vector channels.
        negative_slope: leak of the nonlinearities.
        invariant_dims: hidden sizes of the invariant head's MLP (empty: no invariant head).
        embed_dim, fourier_dim, fourier_scale: its time embedding.
    """

    def __init__(self, code_channels: int, dims: tuple[int, ...], negative_slope: float = 0.2,
                 invariant_dims: tuple[int, ...] = (), embed_dim: int = 32, fourier_dim: int = 16,
                 fourier_scale: float = 1.0) -> None:  # fmt: skip
        super().__init__()
        c_in = code_channels + 4
        self.time_lift = VNLinear(c_in, 1)
        ins = (c_in + 1, *dims[:-1])
        self.layers = nn.Sequential(*(VNLinearLeakyReLU(a, b, negative_slope) for a, b in zip(ins, dims)))
        self.out = VNLinear(dims[-1], 2)
        self.embed_t = self.invariant = None
        if invariant_dims:
            self.embed_t = TimeEmbedding(embed_dim, fourier_dim, fourier_scale, seed=0)
            self.invariant = MLP(3 * (dims[-1] + code_channels + 1) + embed_dim, invariant_dims, 6, zero_last=True)

    def forward(self, z: Tensor, R: Tensor, p: Tensor, t: Tensor) -> tuple[Tensor, Tensor]:
        """One evaluation.

        Args:
            z: (..., 3, C_z) object codes, broadcastable with the batch shape `...`.
            R: (..., 3, 3); p: (..., 3) (normalised frame); t: (...,) times in [0, 1].
        Returns:
            omega_s (..., 3) spatial angular velocity and v (..., 3) linear velocity.
        """
        batch = p.shape[:-1]
        z = z.expand(*batch, *z.shape[-2:])
        v = torch.cat((z, R, p[..., None]), dim=-1)  # columns of R as channels
        v = torch.cat((v, t[..., None, None].to(v) * self.time_lift(v)), dim=-1)
        h = self.layers(v)  # (..., 3, H)
        out = self.out(h)  # (..., 3, 2)
        omega, vel = out[..., 0], out[..., 1]
        if self.invariant is not None:
            Rt = R.transpose(-1, -2)
            local = Rt @ torch.cat((h, z, p[..., None]), dim=-1)  # (..., 3, H + C_z + 1), invariant
            inv = torch.cat((local.flatten(-2), self.embed_t(t)), dim=-1)
            ab = (R @ self.invariant(inv).unflatten(-1, (3, 2)))  # columns: R a, R b
            omega, vel = omega + ab[..., 0], vel + ab[..., 1]
        return omega, vel


class EGFNet(nn.Module):
    """Encoder + velocity field.

    Args:
        config: sizes.
    """

    def __init__(self, config: EGFModelConfig = EGFModelConfig()) -> None:
        super().__init__()
        self.config = config
        self.encoder = VNDGCNN(config.encoder_dims, config.code_channels, config.k, config.negative_slope)
        self.field = VNVelocityField(config.code_channels, config.field_dims, config.negative_slope,
                                     config.invariant_dims, config.embed_dim, config.fourier_dim,
                                     config.fourier_scale)  # fmt: skip

    def encode(self, cloud: Tensor) -> Tensor:
        """Re-centred normalised clouds (B, N, 3) -> object codes z (B, 3, C_z), scaled to unit RMS
        (times the cloud's RMS radius with `keep_size`).

        The mean over points of the encoder's equivariant features nearly cancels on a centred
        cloud (RMS ~1e-4 at initialisation), which left the field blind to the object; dividing
        by the RMS (an invariant) keeps z equivariant and makes it visible, as the shared backbone
        does (`methods.common.object_frame`).
        """
        z = self.encoder(cloud)
        z = z / z.pow(2).mean((-1, -2), keepdim=True).add(_EPS).sqrt()
        if self.config.keep_size:  # magnitude = the cloud's RMS radius: size stays visible
            z = z * cloud.pow(2).sum(-1).mean(-1).sqrt()[..., None, None]
        return z

    def forward(self, z: Tensor, R: Tensor, p: Tensor, t: Tensor) -> tuple[Tensor, Tensor]:
        """One network evaluation (see `VNVelocityField.forward`); z = 0 is the unconditional field."""
        return self.field(z, R, p, t)
