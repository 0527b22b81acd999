"""The per-point trunk every keypoint network runs: an MLP over [object code, embedding, point].

GraspMF's endpoint network and the score/energy networks of the diffusion baselines all run one
MLP over points (gripper keypoints at a pose, or SDF query points), each point seeing the
object's code, its own embedding (plus time features) and its coordinates, DeepSDF-style.

`PointTrunk` computes exactly that function without building the concatenation: the first
layer's weight splits by columns into W_z (object code) and W_e ([embedding, point]), and
W_z z + b is the same for every point and grasp of an object, so it is computed once per code and
broadcast, not once per point. At GraspMF's sizes that is 43 % of the first layer's
multiply-adds (51 of its 118 input columns), a sixth of the trunk's; forward and gradients are
the plain formulation's up to float rounding (`trunk_input` is that formulation, kept for tests).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor, nn
from torch.nn import functional as F

from grasp_bench.methods.common.mlp import MLP

__all__ = ["PointTrunk", "trunk_input"]


def trunk_input(z: Tensor, embedding: Tensor, points: Tensor) -> Tensor:
    """Concatenates [z, embedding, x] per point (the plain formulation of `PointTrunk`'s input).

    Args:
        z: (..., D_z) object codes, broadcastable with the batch shape `...` of the points.
        embedding: (..., M, D) per-point embedding (point and time features already summed).
        points: (..., M, 3) the points themselves.
    Returns:
        (..., M, D_z + D + 3).
    """
    batch = points.shape[:-2]
    z = z.expand(*batch, z.shape[-1])[..., None, :].expand(*points.shape[:-1], -1)
    return torch.cat((z, embedding, points), dim=-1)


class PointTrunk(nn.Sequential):
    """`MLP(code_dim + embed_dim + 3, hidden_dims, out_dim)` then SiLU, on [z, embedding, x].

    A `Sequential` of exactly those two modules, so its parameters keep the names (and shipped
    checkpoints their keys) of the plain `nn.Sequential(MLP(...), nn.SiLU())`.

    Args:
        code_dim: D_z, the object code's length.
        embed_dim: D, the per-point embedding's length.
        hidden_dims, out_dim: the MLP's hidden sizes and output size F.
    """

    def __init__(self, code_dim: int, embed_dim: int, hidden_dims: Sequence[int], out_dim: int) -> None:
        super().__init__(MLP(code_dim + embed_dim + 3, hidden_dims, out_dim), nn.SiLU())
        self.code_dim = code_dim

    def forward(self, z: Tensor, embedding: Tensor, points: Tensor) -> Tensor:  # type: ignore[override]
        """Per-point features.

        Args:
            z: (..., D_z) object codes, broadcastable with the batch shape `...` of the points.
            embedding: (..., M, D); points: (..., M, 3).
        Returns:
            (..., M, F), equal to `nn.Sequential.forward(self, trunk_input(z, embedding, points))`.
        """
        layers = self[0].net
        first: nn.Linear = layers[0]
        w = first.weight  # (H, D_z + D + 3)
        code = F.linear(z, w[:, : self.code_dim], first.bias)  # (..., H): once per object code
        h = F.linear(torch.cat((embedding, points), dim=-1), w[:, self.code_dim :]) + code[..., None, :]
        for layer in layers[1:]:
            h = layer(h)
        return self[1](h)
