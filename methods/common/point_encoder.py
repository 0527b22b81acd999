"""Vector-Neuron point-cloud encoder (a small, configurable VNN-ResnetPointnet after SE3Dif).

Maps a cloud (B, N, 3) to C equivariant 3-vectors (B, C, 3): rotating the cloud by R rotates
every output vector by R. `descriptor` flattens them to (B, 3C) numbers for plain MLPs.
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
)

__all__ = ["VNEncoderConfig", "knn_edge_features", "VNPointEncoder"]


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


def knn_edge_features(points: Tensor, k: int) -> Tensor:
    """kNN edge features [x_j - x_i, x_i, x_j x x_i] of every point and its k nearest neighbours.

    Neighbours include the point itself (its own edge has x_j - x_i = 0).

    Args:
        points: (B, N, 3).
        k: neighbours per point (clamped to N).
    Returns:
        (B, 3, 3, N, k) VN features: 3 vector channels per edge.
    """
    k = min(k, points.shape[1])
    idx = torch.cdist(points, points).topk(k, dim=-1, largest=False).indices  # (B, N, k)
    neighbours = torch.gather(
        points[:, None].expand(-1, points.shape[1], -1, -1),
        2,
        idx[..., None].expand(-1, -1, -1, 3),
    )  # (B, N, k, 3)
    centre = points[:, :, None].expand_as(neighbours)
    edges = torch.stack(
        (neighbours - centre, centre, torch.linalg.cross(neighbours, centre, dim=-1)), dim=1
    )  # (B, 3, N, k, 3)
    return edges.permute(0, 1, 4, 2, 3)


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

    def forward(self, points: Tensor) -> Tensor:
        """Equivariant vectors of a batch of clouds.

        Args:
            points: (B, N, 3).
        Returns:
            (B, C, 3).
        """
        net = vn_mean_pool(self.edge(knn_edge_features(points, self.config.k)))  # (B, h, 3, N)
        net = self.lift(net)
        for i, block in enumerate(self.blocks):
            if i > 0:  # SE3Dif concatenates each point's features with their mean over the cloud
                net = torch.cat((net, vn_mean_pool(net, keepdim=True).expand_as(net)), dim=1)
            net = block(net)
        return self.out(self.out_act(vn_mean_pool(net)))

    def descriptor(self, points: Tensor) -> Tensor:
        """Flattened output vectors z.

        Args:
            points: (B, N, 3).
        Returns:
            (B, 3C), channel-major (c0x, c0y, c0z, c1x, ...).
        """
        return self.forward(points).flatten(1)
