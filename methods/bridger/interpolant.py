"""BRIDGER's stochastic interpolant (public default `power3`, gamma `(2t(t-1))^0.5`) and its losses.

For a source sample x0, a data sample x1 (6-vectors) and z = d N(0, I):
    x_t = a(t) x0 + (1 - a(t)) x1 + gamma(t) z,  a(t) = (1 - t)^3,
    dI/dt = 3 (1 - t)^2 (x1 - x0),
    gamma(t) = sqrt(2 t (1 - t)),  gamma'(t) = (1 - 2t) / sqrt(2 (t - t^2) + eps),
so x_0 = x0 and x_1 = x1 exactly (gamma vanishes at both ends). Three heads are trained on the same
t and x_t, each by a quadratic loss whose minimiser is a conditional expectation:
    velocity v:  |v|^2 / 2 - dI . v                 -> v = E[dI | x_t],
    score s:     |s|^2 / 2 + z . s                  -> s = -E[z | x_t],
    drift b:     |b|^2 / 2 - (dI + gamma' z) . b    -> b = E[dI + gamma' z | x_t].
"""

from __future__ import annotations

from torch import Tensor

__all__ = ["alpha", "gamma", "gamma_dot", "gamma_inv", "interpolate", "si_losses"]


def alpha(t: Tensor) -> Tensor:
    """Weight (1 - t)^3 of the source, (...,)."""
    return (1.0 - t) ** 3


def gamma(t: Tensor) -> Tensor:
    """sqrt(2 t (1 - t)), (...,) (the public 1.4142 sqrt(t (1 - t)))."""
    return (2.0 * t * (1.0 - t)).clamp_min(0.0).sqrt()


def gamma_dot(t: Tensor, eps: float = 1e-4) -> Tensor:
    """gamma'(t) = (1 - 2t) / sqrt(2 (t - t^2) + eps), (...,) (eps keeps it finite at the ends)."""
    return (1.0 - 2.0 * t) / (2.0 * (t - t * t) + eps).sqrt()


def gamma_inv(t: Tensor, max_value: float = 200.0) -> Tensor:
    """1 / gamma(t) clamped to [0, max_value], (...,)."""
    return gamma(t).reciprocal().clamp(0.0, max_value)


def interpolate(x0: Tensor, x1: Tensor, t: Tensor, z: Tensor) -> tuple[Tensor, Tensor]:
    """x_t and dI/dt.

    Args:
        x0, x1, z: (..., D); t: (...,).
    Returns:
        x_t (..., D) and dI/dt (..., D).
    """
    a, t_ = alpha(t)[..., None], t[..., None]
    xt = a * x0 + (1.0 - a) * x1 + gamma(t)[..., None] * z
    return xt, 3.0 * (1.0 - t_) ** 2 * (x1 - x0)


def si_losses(v: Tensor, s: Tensor, b: Tensor, dI: Tensor, z: Tensor, g_dot: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """The three per-sample losses (see the module docstring), summed over D.

    Args:
        v, s, b: (..., D) head outputs at x_t; dI, z: (..., D); g_dot: (...,) gamma'(t).
    Returns:
        velocity, score and drift losses, each (...,).
    """
    lv = (0.5 * v * v - dI * v).sum(-1)
    ls = (0.5 * s * s + z * s).sum(-1)
    lb = (0.5 * b * b - (dI + g_dot[..., None] * z) * b).sum(-1)
    return lv, ls, lb
