"""The VN-DGCNN encoder of EquiGraspFlow: dynamic-graph edge convolutions on Vector-Neuron features.

Features are channels-last VN tensors (B, N, 3, C) (`methods.common.vn_layers`). Layer l rebuilds
a kNN graph (k neighbours, the point itself included) in the space of its input features
flattened to 3C numbers (layer 0: the raw points), forms the edge features [x_j - x_i, x_i]
(2C vector channels), applies VNLinear + VN leaky ReLU per edge and averages over the neighbours
(mean, as in the public code after its April 2025 fix). All layer outputs are concatenated, mixed
by VNLinear + a VN leaky ReLU with one shared direction, and averaged over the points: the
object code z (B, 3, C_z) rotates with the cloud (z -> Q z for a cloud x -> Q x), and it is
invariant to the order of the points. Distances between rotated features are unchanged, so the
kNN graphs, and hence the whole encoder, are exactly equivariant.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor, nn

from grasp_bench.methods.api import VNLeakyReLU, VNLinear, knn_indices, vn_relu_ratio

__all__ = ["VNEdgeConv", "VNDGCNN", "SharedDirectionVNLeakyReLU"]


class SharedDirectionVNLeakyReLU(nn.Module):
    """VN leaky ReLU with one learned direction d = U x (U: 1 x C) for all channels (the public
    `share_nonlinearity=True`): x - (1 - slope) min(<x, d>, 0) / (|d|^2 + eps) d per channel.

    Args:
        channels: C.
        negative_slope: leak in [0, 1).
    """

    def __init__(self, channels: int, negative_slope: float = 0.2) -> None:
        super().__init__()
        self.direction = VNLinear(channels, 1)
        self.negative_slope = negative_slope

    def forward(self, x: Tensor) -> Tensor:
        """(..., 3, C) -> (..., 3, C)."""
        d = self.direction(x)  # (..., 3, 1)
        dot = (x * d).sum(-2, keepdim=True)  # (..., 1, C)
        ratio = vn_relu_ratio(dot, (d * d).sum(-2, keepdim=True).expand_as(dot))
        return x - (1.0 - self.negative_slope) * ratio * d


def _gather_neighbours(x: Tensor, idx: Tensor) -> Tensor:
    """x (B, N, 3, C), idx (B, N, k) -> (B, N, k, 3, C) features of every point's neighbours."""
    b, n, k = idx.shape
    flat = x.reshape(b, n, -1)
    out = flat.gather(1, idx.reshape(b, n * k, 1).expand(-1, -1, flat.shape[-1]))
    return out.view(b, n, k, *x.shape[2:])


class VNEdgeConv(nn.Module):
    """One dynamic-graph edge convolution: mean_j act(W [x_j - x_i, x_i]) over the k neighbours.

    W [x_j - x_i, x_i] = W_a x_j + (W_b - W_a) x_i with W = [W_a | W_b], so the per-edge linear
    map is one per-point matmul and a gather.

    Args:
        in_channels: C_in.
        out_channels: C_out.
        negative_slope: leak of the VN leaky ReLU.
    """

    def __init__(self, in_channels: int, out_channels: int, negative_slope: float = 0.2) -> None:
        super().__init__()
        self.in_channels = in_channels
        self.linear = VNLinear(2 * in_channels, out_channels)
        self.act = VNLeakyReLU(out_channels, negative_slope)

    def forward(self, x: Tensor, idx: Tensor) -> Tensor:
        """x (B, N, 3, C_in), kNN indices (B, N, k) -> (B, N, 3, C_out)."""
        w = self.linear.map.weight  # (C_out, 2 C_in)
        w_a, w_b = w[:, : self.in_channels], w[:, self.in_channels :]
        neighbour = _gather_neighbours(x @ w_a.T, idx)  # W_a x_j: (B, N, k, 3, C_out)
        centre = (x @ (w_b - w_a).T)[:, :, None]  # (W_b - W_a) x_i: (B, N, 1, 3, C_out)
        return self.act(neighbour + centre).mean(2)


class VNDGCNN(nn.Module):
    """Edge convolutions with dynamic kNN -> concatenation -> VNLinear + shared-direction VN leaky
    ReLU -> mean over points.

    Args:
        dims: output channels of the edge convolutions (the first reads 1 channel, the points).
        out_channels: C_z.
        k: neighbours per point.
        negative_slope: leak of the nonlinearities.
    """

    def __init__(self, dims: Sequence[int], out_channels: int, k: int, negative_slope: float = 0.2) -> None:
        super().__init__()
        self.k = k
        ins = (1, *dims[:-1])
        self.convs = nn.ModuleList(VNEdgeConv(a, b, negative_slope) for a, b in zip(ins, dims))
        self.mix = VNLinear(sum(dims), out_channels)
        self.mix_act = SharedDirectionVNLeakyReLU(out_channels, negative_slope)

    def forward(self, points: Tensor) -> Tensor:
        """Object codes of re-centred clouds.

        Args:
            points: (B, N, 3).
        Returns:
            z (B, 3, C_z), equivariant vectors.
        """
        if points.dim() != 3 or points.shape[-1] != 3:
            raise ValueError(f"points must be (B, N, 3), got shape {tuple(points.shape)}")
        x, outs = points[..., None], []
        for conv in self.convs:
            idx = knn_indices(x.flatten(-2), self.k)  # the graph of this layer's input features
            x = conv(x, idx)
            outs.append(x)
        feats = self.mix_act(self.mix(torch.cat(outs, dim=-1)))  # (B, N, 3, C_z)
        return feats.mean(1)
