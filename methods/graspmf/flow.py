"""Closed-form flow-map maths of GraspMF on G = SO(3) x R^3 (endpoint parameterisation).

A grasp is a pair (R, p) with R (..., 3, 3) and p (..., 3). The network predicts an endpoint
H1_hat = (R1_hat, p1_hat); the average velocity and the flow map follow from it in closed form
(paper eqs. trivialized_avg_def, flow_map, flow_map_factors). Time arguments broadcast against
the batch shape `...` (floats or tensors). The pieces other methods share (relative log,
geodesic interpolant, Lie-Euler step, prior) are in `grasp_bench.methods.common.se3`.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import Tensor

from grasp_bench.methods.api import lie_euler_step, relative_log

__all__ = ["Predictor", "average_velocity", "flow_map", "sample_flow_map"]

# X(R, p, s, t) -> (R1_hat, p1_hat): the endpoint predictor at state (R, p) for the interval [s, t].
Predictor = Callable[[Tensor, Tensor, Tensor, Tensor], tuple[Tensor, Tensor]]


def _time(t: Tensor | float, like: Tensor) -> Tensor:
    """A time argument as a tensor like `like`, with a trailing axis for broadcasting."""
    return torch.as_tensor(t, dtype=like.dtype, device=like.device)[..., None]


def average_velocity(
    R: Tensor, p: Tensor, R1_hat: Tensor, p1_hat: Tensor, s: Tensor | float
) -> tuple[Tensor, Tensor]:
    """Model average velocity u(H, s, t) = log(H^-1 H1_hat) / (1 - s) (eq. trivialized_avg_def).

    The interval end t enters only through the prediction H1_hat = X(H, s, t).

    Args:
        R, R1_hat: (..., 3, 3).
        p, p1_hat: (..., 3).
        s: scalar or (...,), strictly below 1.
    Returns:
        Rotational (..., 3) and translational (..., 3) parts in the Lie algebra.
    """
    omega, v = relative_log(R, p, R1_hat, p1_hat)
    horizon = 1.0 - _time(s, omega)
    return omega / horizon, v / horizon


def flow_map(
    R: Tensor,
    p: Tensor,
    R1_hat: Tensor,
    p1_hat: Tensor,
    s: Tensor | float,
    t: Tensor | float,
) -> tuple[Tensor, Tensor]:
    """Induced flow map Phi(H, s, t) = Exp_H(((t-s)/(1-s)) Log_H(H1_hat)) (eq. flow_map_factors).

    Args:
        R, R1_hat: (..., 3, 3) state and predicted endpoint rotations.
        p, p1_hat: (..., 3) state and predicted endpoint translations.
        s, t: scalars or (...,), with s <= t and s < 1.
    Returns:
        R (..., 3, 3) <- R exp(a log(R^T R1_hat)) and p (..., 3) <- p + a (p1_hat - p),
        with a = (t - s) / (1 - s).
    """
    omega, v = relative_log(R, p, R1_hat, p1_hat)
    s_, t_ = (torch.as_tensor(x, dtype=omega.dtype, device=omega.device) for x in (s, t))
    return lie_euler_step(R, p, omega, v, (t_ - s_) / (1.0 - s_))


def sample_flow_map(predict: Predictor, R0: Tensor, p0: Tensor, T: int) -> tuple[Tensor, Tensor]:
    """H_{k+1} = Phi(H_k, t_k, t_{k+1}) on the uniform partition t_k = k / T (eq. inference_iter).

    One predictor call per step. The last step returns the prediction itself, since
    Phi(H, s, 1) = X(H, s, 1); in particular T = 1 returns X(H0, 0, 1).

    Args:
        predict: endpoint predictor X(R, p, s, t), called with s and t of shape (...,).
        R0: (..., 3, 3) prior rotations.
        p0: (..., 3) prior translations.
        T: number of steps (>= 1).
    Returns:
        R1 (..., 3, 3) and p1 (..., 3).
    """
    if T < 1:
        raise ValueError(f"T must be >= 1, got {T}")
    batch = p0.shape[:-1]

    def times(k: int) -> tuple[Tensor, Tensor]:
        s = torch.full(batch, k / T, dtype=p0.dtype, device=p0.device)
        return s, torch.full(batch, (k + 1) / T, dtype=p0.dtype, device=p0.device)

    R, p = R0, p0
    for k in range(T - 1):
        s, t = times(k)
        R, p = flow_map(R, p, *predict(R, p, s, t), s, t)
    return predict(R, p, *times(T - 1))
