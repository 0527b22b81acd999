"""Vector-Neuron layers (Deng et al. 2021): linear maps and nonlinearities on lists of 3-vectors.

A VN feature is a channels-last tensor of shape (..., 3, C): C vector channels, each a 3-vector
along axis -2, over any leading batch/point axes. Channels last makes every channel mixing one
contiguous matmul over the last axis. Every layer here commutes with a rotation acting on the
3-axis (SO(3)-equivariance), because it mixes channels linearly and only uses dot products
otherwise. `grasp_bench.methods.common.vn_reference` holds the same layers written channel-first.
The VN leaky ReLU has a hand-written backward (about 2.5x faster than autograd's on CPU); it is
differentiable once: a second derivative through it raises instead of being silently wrong.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn
from torch.autograd.function import once_differentiable

__all__ = [
    "VNLinear",
    "VNLeakyReLU",
    "VNLinearLeakyReLU",
    "VNResnetBlock",
    "vn_mean_pool",
    "vn_relu_ratio",
]

EPS = 1e-6  # keeps the projection finite when a direction vanishes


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
        """(..., 3, C_in) -> (..., 3, C_out)."""
        return self.map(x)


def _ratio_and_derivative(dot: Tensor, d_sq: Tensor, derivative: bool) -> tuple[Tensor, Tensor]:
    """ratio = min(dot, 0) / (d_sq + eps) and, if `derivative`, n = [dot < 0] / (d_sq + eps) =
    d ratio / d dot (else n is 1 / (d_sq + eps)).

    The mask comes from a sign, not a comparison: boolean masks are slow on CPU.
    """
    numerator = dot.clamp(max=0.0)
    n = (d_sq + EPS).reciprocal_()
    ratio = numerator * n
    if derivative:
        n.mul_(numerator.sign_()).neg_()  # sign(min(dot, 0)) = -[dot < 0]
    return ratio, n


class _ReLURatio(torch.autograd.Function):
    """min(dot, 0) / (d_sq + eps), elementwise, with a hand-written backward.

    Autograd's backward of the same expression runs about twice as many full-size kernels (the
    clamp's mask, the division's two terms); this one keeps n = [dot < 0] / (d_sq + eps):
    d ratio / d dot = n and d ratio / d d_sq = -ratio n.
    """

    @staticmethod
    def forward(ctx, dot: Tensor, d_sq: Tensor) -> Tensor:  # noqa: ANN001
        ratio, n = _ratio_and_derivative(dot, d_sq, any(ctx.needs_input_grad))
        ctx.save_for_backward(n, ratio)
        return ratio

    @staticmethod
    @once_differentiable
    def backward(ctx, grad: Tensor) -> tuple[Tensor, Tensor]:  # noqa: ANN001
        n, ratio = ctx.saved_tensors
        grad_dot = grad * n
        return grad_dot, (grad_dot * ratio).neg_()


def vn_relu_ratio(dot: Tensor, d_sq: Tensor) -> Tensor:
    """The share of the direction d that the VN-ReLU subtracts from a feature q.

    With dot = <q, d> and d_sq = |d|^2, the VN-ReLU is q where dot >= 0 and q - dot / |d|^2 d
    otherwise, i.e. q - ratio d with ratio = min(dot, 0) / (|d|^2 + eps). The leaky version
    slope q + (1 - slope) relu is q - (1 - slope) ratio d.

    Args:
        dot, d_sq: the same shape (any).
    Returns:
        ratio, that shape.
    """
    return _ReLURatio.apply(dot, d_sq)


class _VNLeakyReLUFunction(torch.autograd.Function):
    """x - (1 - slope) vn_relu_ratio(<x, d>, |d|^2) d over the 3-axis -2, hand-differentiated.

    With c the subtracted share and g the output gradient: dL/dc = -<g, d>; the gradient then
    flows through dot (to x and d) and |d|^2 (to d) as in `_ReLURatio`. Four full-size kernels
    replace the dozen that autograd runs for the broadcast (..., 1, C) coefficient.
    """

    @staticmethod
    def forward(ctx, x: Tensor, d: Tensor, negative_slope: float) -> Tensor:  # noqa: ANN001
        dot = (x * d).sum(-2, keepdim=True)
        d_sq = (d * d).sum(-2, keepdim=True)
        ratio, inv = _ratio_and_derivative(dot, d_sq, any(ctx.needs_input_grad))
        share = 1.0 - negative_slope
        c = ratio * share  # (..., 1, C)
        ctx.save_for_backward(x, d, c, inv)
        ctx.share = share
        return torch.addcmul(x, c, d, value=-1.0)

    @staticmethod
    @once_differentiable
    def backward(ctx, grad: Tensor) -> tuple[Tensor, Tensor, None]:  # noqa: ANN001
        x, d, c, inv = ctx.saved_tensors
        grad_c = (grad * d).sum(-2, keepdim=True).neg_()
        grad_dot = grad_c * inv * ctx.share
        grad_d_sq2 = grad_c * c * inv * -2.0  # twice dL/d|d|^2 (d|d|^2/dd = 2d), dc/d|d|^2 = -c inv
        grad_x = torch.addcmul(grad, grad_dot, d)
        grad_d = torch.addcmul(torch.addcmul(-c * grad, grad_dot, x), grad_d_sq2, d)
        return grad_x, grad_d, None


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
        """(..., 3, C) -> (..., 3, C)."""
        d = self.direction(x).expand_as(x)  # a shared direction (..., 3, 1) serves every channel
        return _VNLeakyReLUFunction.apply(x, d, self.negative_slope)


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
        """(..., 3, C_in) -> (..., 3, C_out)."""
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
        """(..., 3, C_in) -> (..., 3, C_out)."""
        return self.shortcut(x) + self.fc1(self.act1(self.fc0(self.act0(x))))


def vn_mean_pool(x: Tensor, dim: int, keepdim: bool = False) -> Tensor:
    """Mean over a point/neighbour axis `dim` (equivariant, permutation invariant)."""
    return x.mean(dim=dim, keepdim=keepdim)
