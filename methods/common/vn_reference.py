"""The readable definition of `VNPointEncoder`, used as the test oracle and by `bench encoder`.

Written channel-first, (B, C, 3, ...), with the obvious formulas: materialised kNN edge features,
VNLinear as channel mixing, the VN leaky ReLU by its definition. It takes its parameters from a
`VNPointEncoder`'s state_dict (or `dict(encoder.named_parameters())`, so that gradients reach the
encoder's parameters), which is how the fast module's fusions are checked against it. The
formulas are those the encoder itself ran before its fast layout (commit 50d8efc), so the
speed-up that `grasp-bench bench encoder` reports is the speed-up over that version.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch
from torch import Tensor
from torch.nn import functional as F

from grasp_bench.methods.common.point_encoder import VNEncoderConfig

__all__ = ["edge_features", "vn_linear", "vn_leaky_relu", "edge_layer", "reference_encoder"]

_EPS = 1e-6


def edge_features(points: Tensor, k: int) -> Tensor:
    """kNN edge features [x_j - x_i, x_i, x_j x x_i] of every point and its k nearest neighbours.

    Neighbours include the point itself (its own edge has x_j - x_i = 0).

    Args:
        points: (B, N, 3).
        k: neighbours per point (clamped to N).
    Returns:
        (B, 3, 3, N, k): 3 vector channels per edge.
    """
    k = min(k, points.shape[1])
    idx = torch.cdist(points, points).topk(k, dim=-1, largest=False).indices  # (B, N, k)
    neighbours = torch.stack([cloud[i] for cloud, i in zip(points, idx)])  # (B, N, k, 3)
    centre = points[:, :, None].expand_as(neighbours)
    cross = torch.linalg.cross(neighbours, centre, dim=-1)
    edges = torch.stack((neighbours - centre, centre, cross), dim=1)  # (B, 3, N, k, 3)
    return edges.permute(0, 1, 4, 2, 3)


def vn_linear(weight: Tensor, x: Tensor) -> Tensor:
    """Channel mixing: weight (C_out, C_in), x (B, C_in, 3, ...) -> (B, C_out, 3, ...)."""
    return F.linear(x.movedim(1, -1), weight).movedim(-1, 1)


def vn_leaky_relu(weight: Tensor, x: Tensor, negative_slope: float) -> Tensor:
    """VN leaky ReLU with direction d = weight x, on x (B, C, 3, ...) -> (B, C, 3, ...)."""
    d = vn_linear(weight, x)
    dot = (x * d).sum(2, keepdim=True)
    projected = x - dot / ((d * d).sum(2, keepdim=True) + _EPS) * d
    relu = torch.where(dot >= 0, x, projected)
    return negative_slope * x + (1.0 - negative_slope) * relu


def edge_layer(params: Mapping[str, Tensor], points: Tensor, k: int) -> Tensor:
    """The first layer: VNLinear + VN-ReLU per edge, then the mean over neighbours.

    Args:
        params: the encoder's parameters by state_dict key.
        points: (B, N, 3).
        k: neighbours.
    Returns:
        (B, h, 3, N).
    """
    edges = vn_linear(params["edge.linear.map.weight"], edge_features(points, k))
    return vn_leaky_relu(params["edge.act.direction.map.weight"], edges, 0.0).mean(-1)


def _block(params: Mapping[str, Tensor], prefix: str, x: Tensor, negative_slope: float) -> Tensor:
    """VNResnetBlock: shortcut(x) + fc1(act1(fc0(act0(x)))), channel-first."""

    def w(name: str) -> Tensor:
        return params[f"{prefix}.{name}.map.weight"]

    inner = vn_linear(w("fc0"), vn_leaky_relu(w("act0.direction"), x, negative_slope))
    inner = vn_linear(w("fc1"), vn_leaky_relu(w("act1.direction"), inner, negative_slope))
    return vn_linear(w("shortcut"), x) + inner


def reference_encoder(
    params: Mapping[str, Tensor], points: Tensor, config: VNEncoderConfig, negative_slope: float = 0.2
) -> Tensor:
    """`VNPointEncoder(config).forward` written out: (B, N, 3) -> (B, C, 3).

    Args:
        params: the encoder's parameters by state_dict key.
        points: (B, N, 3).
        config: the encoder's sizes.
        negative_slope: leak of the residual blocks' nonlinearities (VNResnetBlock's default).
    """
    net = vn_linear(params["lift.map.weight"], edge_layer(params, points, config.k))
    for i in range(config.num_blocks):
        if i > 0:  # each point's features with their mean over the cloud
            net = torch.cat((net, net.mean(-1, keepdim=True).expand_as(net)), dim=1)
        net = _block(params, f"blocks.{i}", net, negative_slope)
    pooled = vn_leaky_relu(params["out_act.direction.map.weight"], net.mean(-1), 0.0)
    return vn_linear(params["out.map.weight"], pooled)
