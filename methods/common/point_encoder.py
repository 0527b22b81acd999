"""Vector-Neuron point-cloud encoder (a small, configurable VNN-ResnetPointnet after SE3Dif).

Maps a cloud (B, N, 3) to C equivariant 3-vectors (B, C, 3): rotating the cloud by R rotates
every output vector by R. `descriptor` flattens them to (B, 3C) numbers for plain MLPs.

Features are channels-last, (B, N, 3, C), so that every VNLinear is one contiguous matmul, and
the first (edge) layer is fused analytically (see `VNPointEncoder.edge_layer`): no per-edge
VN feature is ever materialised. `vn_reference` holds the same function written out plainly.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor, nn

from grasp_bench.methods.common.vn_layers import (
    VNLeakyReLU,
    VNLinear,
    VNLinearLeakyReLU,
    VNResnetBlock,
    vn_mean_pool,
    vn_relu_ratio,
)

__all__ = ["VNEncoderConfig", "knn_indices", "VNPointEncoder"]


@dataclass(frozen=True)
class VNEncoderConfig:
    """Sizes of `VNPointEncoder` (SE3Dif: hidden 128, out 44, k 20, 5 blocks).

    Attributes:
        hidden_channels: vector channels inside the residual blocks.
        out_channels: C, the number of output 3-vectors.
        k: neighbours of the kNN graph on the raw points.
        num_blocks: residual blocks.
    """

    hidden_channels: int = 32
    out_channels: int = 16
    k: int = 16
    num_blocks: int = 3


def knn_indices(points: Tensor, k: int) -> Tensor:
    """Indices of every point's k nearest neighbours, the point itself included.

    Args:
        points: (B, N, 3).
        k: neighbours per point (clamped to N).
    Returns:
        (B, N, k) indices into N.
    """
    k = min(k, points.shape[1])
    with torch.no_grad():  # indices carry no gradient; skip recording the (B, N, N) distances
        return torch.cdist(points, points).topk(k, dim=-1, largest=False).indices


class VNPointEncoder(nn.Module):
    """kNN edge VN layer -> mean over neighbours -> VN residual blocks with global-mean context
    -> mean over points -> VN-ReLU -> VNLinear.

    Args:
        config: layer sizes.
    """

    def __init__(self, config: VNEncoderConfig = VNEncoderConfig()) -> None:
        super().__init__()
        h = config.hidden_channels
        self.config = config
        self.edge = VNLinearLeakyReLU(3, h, negative_slope=0.0)
        self.lift = VNLinear(h, 2 * h)
        self.blocks = nn.ModuleList(VNResnetBlock(2 * h, h) for _ in range(config.num_blocks))
        self.out_act = VNLeakyReLU(h, negative_slope=0.0)
        self.out = VNLinear(h, config.out_channels)

    @property
    def descriptor_dim(self) -> int:
        """Length 3C of the flattened descriptor."""
        return 3 * self.config.out_channels

    def edge_layer(self, points: Tensor) -> Tensor:
        """The first layer, VNLinear + VN leaky ReLU on every kNN edge, averaged over neighbours.

        Edge (i, j) has the three vector channels E = [x_j - x_i, x_i, x_j x x_i]; the layer
        computes q = W E and d = U q = V E per channel (W: h x 3, U: h x h, V = U W), then
        out_i = mean_j (q - (1 - slope) s d) with s = vn_relu_ratio(<q, d>, |d|^2). Rather than
        materialising q and d (h vectors per edge), it uses that both are 3-term mixes of E:
          - <q, d> and |d|^2 are quadratic forms in the Gram matrix of E, and the cross product
            is orthogonal to x_i and x_j, so 4 numbers per edge give all 2h of them (matmuls);
          - mean_j q = W mean_j E, as the cross product is linear in x_j: mean_j (x_j x x_i) =
            (mean_j x_j) x x_i;
          - likewise, with S = mean_j s x_j and sigma = mean_j s per point and channel,
            mean_j s E = [S - sigma x_i, sigma x_i, S x x_i] and mean_j s d = V (mean_j s E);
            one small matmul per point gives S, sigma and S x x_i = mean_j s (x_j x x_i).
        Only the scalars s (B, N, k, h) exist per edge and channel. The mean over neighbours is
        taken after the nonlinearity, as in the definition; these identities keep it exact.

        Args:
            points: (B, N, 3).
        Returns:
            (B, N, 3, h).
        """
        if points.dim() != 3 or points.shape[-1] != 3:
            raise ValueError(f"points must be (B, N, 3), got shape {tuple(points.shape)}")
        w = self.edge.linear.map.weight  # (h, 3)
        v = self.edge.act.direction.map.weight @ w  # (h, 3)
        idx = knn_indices(points, self.config.k)  # (B, N, k)
        b, n, k = idx.shape
        x_j = points.gather(1, idx.reshape(b, n * k, 1).expand(-1, -1, 3)).view(b, n, k, 3)
        diff = x_j - points[:, :, None]  # (B, N, k, 3)
        # The nonzero Gram entries <E_0,E_0>, <E_0,E_1>, <E_1,E_1>, <E_2,E_2>: (B, N, k, 4);
        # |x_j x x_i|^2 = |(x_j - x_i) x x_i|^2 by Lagrange's identity (exactly 0 on the self edge).
        g00, g01 = (diff * diff).sum(-1), (diff * points[:, :, None]).sum(-1)
        g11 = (points * points).sum(-1, keepdim=True).expand_as(g00)
        gram = torch.stack((g00, g01, g11, (g00 * g11 - g01 * g01).clamp(min=0.0)), dim=-1)
        # <q_c, d_c> = sum_ab w_ca v_cb G_ab and |d_c|^2 = sum_ab v_ca v_cb G_ab, G symmetric.
        (w0, w1, w2), (v0, v1, v2) = w.T, v.T
        dot = gram @ torch.stack((w0 * v0, w0 * v1 + w1 * v0, w1 * v1, w2 * v2))
        d_sq = gram @ torch.stack((v0 * v0, 2 * v0 * v1, v1 * v1, v2 * v2))
        s = vn_relu_ratio(dot, d_sq)  # (B, N, k, h); the leak's (1 - slope) is applied per point
        # One batched (7 x k) @ (k x h) per point gives S, S x x_i = mean_j s (x_j x x_i) and sigma.
        rows = torch.cat((x_j, torch.linalg.cross(x_j, points[:, :, None].expand_as(x_j), dim=-1),
                          torch.ones_like(x_j[..., :1])), dim=-1)  # fmt: skip  # (B, N, k, 7)
        share = (1.0 - self.edge.act.negative_slope) / k
        s_x, s_cross, sigma = (rows.transpose(-1, -2) @ s * share).split((3, 3, 1), dim=-2)
        x_i, mean_j = points[..., None], x_j.mean(2)[..., None]  # (B, N, 3, 1)
        # mean_j q - mean_j (1 - slope) s d, each W or V applied to [E_0, E_1, E_2] means.
        mean_q = w0 * (mean_j - x_i) + w1 * x_i + w2 * torch.linalg.cross(mean_j, x_i, dim=-2)
        mean_sd = v0 * s_x + (v1 - v0) * sigma * x_i + v2 * s_cross
        return mean_q - mean_sd

    def forward(self, points: Tensor) -> Tensor:
        """Equivariant vectors of a batch of clouds.

        Args:
            points: (B, N, 3).
        Returns:
            (B, C, 3).
        """
        net = self.lift(self.edge_layer(points))  # (B, N, 3, 2h)
        for i, block in enumerate(self.blocks):
            if i > 0:  # SE3Dif concatenates each point's features with their mean over the cloud
                net = torch.cat((net, vn_mean_pool(net, 1, keepdim=True).expand_as(net)), dim=-1)
            net = block(net)
        return self.out(self.out_act(vn_mean_pool(net, 1))).transpose(1, 2)

    def descriptor(self, points: Tensor) -> Tensor:
        """Flattened output vectors z.

        Args:
            points: (B, N, 3).
        Returns:
            (B, 3C), channel-major (c0x, c0y, c0z, c1x, ...).
        """
        return self.forward(points).flatten(1)

