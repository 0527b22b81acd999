"""Vector-Neuron layers (Deng et al. 2021): linear maps and nonlinearities on lists of 3-vectors.

A VN feature is a tensor of shape (B, C, 3, ...): C vector channels, each a 3-vector, over any
trailing point/neighbour axes. Every layer here commutes with a rotation acting on the 3-axis
(SO(3)-equivariance), because it mixes channels linearly and only uses dot products otherwise.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

__all__ = ["VNLinear", "VNLeakyReLU", "VNLinearLeakyReLU", "VNResnetBlock", "vn_mean_pool"]

_EPS = 1e-6


class VNLinear(nn.Module):
    """Channel mixing W (C_out x C_in) applied to every vector component, no bias.

    Args:
        in_channels: C_in.
        out_channels: C_out.
    """

    def __init__(self, in_channels: int, out_channels: int) -> None:
        super().__init__()
        self.map = nn.Linear(in_channels, out_channels, bias=False)

    def forward(self, x: Tensor) -> Tensor:
        """(B, C_in, 3, ...) -> (B, C_out, 3, ...)."""
        return self.map(x.movedim(1, -1)).movedim(-1, 1)


class VNLeakyReLU(nn.Module):
    """VN leaky ReLU: removes (a share of) each vector's component against a learned direction.

    For feature q and direction d = U q, the output keeps q where <q, d> >= 0 and otherwise
    subtracts its projection on d; `negative_slope` blends that with q (0 gives the VN-ReLU).

    Args:
        channels: C.
        negative_slope: leak in [0, 1).
        share_direction: one direction for all channels instead of one per channel.
    """

    def __init__(self, channels: int, negative_slope: float = 0.2, share_direction: bool = False):
        super().__init__()
        self.direction = VNLinear(channels, 1 if share_direction else channels)
        self.negative_slope = negative_slope

    def forward(self, x: Tensor) -> Tensor:
        """(B, C, 3, ...) -> (B, C, 3, ...)."""
        d = self.direction(x)
        dot = (x * d).sum(2, keepdim=True)
        projected = x - (dot / ((d * d).sum(2, keepdim=True) + _EPS)) * d
        relu = torch.where(dot >= 0, x, projected)
        return self.negative_slope * x + (1.0 - self.negative_slope) * relu


class VNLinearLeakyReLU(nn.Module):
    """VNLinear followed by VNLeakyReLU.

    Args:
        in_channels: C_in.
        out_channels: C_out.
        negative_slope: leak of the nonlinearity.
    """

    def __init__(self, in_channels: int, out_channels: int, negative_slope: float = 0.2) -> None:
        super().__init__()
        self.linear = VNLinear(in_channels, out_channels)
        self.act = VNLeakyReLU(out_channels, negative_slope)

    def forward(self, x: Tensor) -> Tensor:
        """(B, C_in, 3, ...) -> (B, C_out, 3, ...)."""
        return self.act(self.linear(x))


class VNResnetBlock(nn.Module):
    """Pre-activation residual block: shortcut(x) + fc1(act(fc0(act(x)))).

    As in SE3Dif's VNResnetBlockFC, fc1 starts at zero so the block starts as its shortcut.

    Args:
        in_channels: C_in.
        out_channels: C_out.
        hidden_channels: width of the inner layer (default: C_out).
        negative_slope: leak of the nonlinearities.
    """

    def __init__(
        self,
        in_channels: int,
        out_channels: int,
        hidden_channels: int | None = None,
        negative_slope: float = 0.2,
    ) -> None:
        super().__init__()
        hidden = out_channels if hidden_channels is None else hidden_channels
        self.act0 = VNLeakyReLU(in_channels, negative_slope)
        self.fc0 = VNLinear(in_channels, hidden)
        self.act1 = VNLeakyReLU(hidden, negative_slope)
        self.fc1 = VNLinear(hidden, out_channels)
        nn.init.zeros_(self.fc1.map.weight)
        self.shortcut = VNLinear(in_channels, out_channels)

    def forward(self, x: Tensor) -> Tensor:
        """(B, C_in, 3, N) -> (B, C_out, 3, N)."""
        return self.shortcut(x) + self.fc1(self.act1(self.fc0(self.act0(x))))


def vn_mean_pool(x: Tensor, dim: int = -1, keepdim: bool = False) -> Tensor:
    """Mean over a point/neighbour axis (equivariant, permutation invariant)."""
    return x.mean(dim=dim, keepdim=keepdim)
