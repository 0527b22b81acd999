"""The 4th-order Runge-Kutta-Munthe-Kaas integrator on SO(3) x R^3 (EquiGraspFlow's sampler).

The ODE is R' = R hat(A), p' = v with the body angular velocity A = R^T omega_s of a field that
returns the spatial omega_s (EquiGraspFlow's output) and v. Each step of length h writes the
rotation as R_n Exp(u) and integrates u' = dexp^-1_{-u}(A) = A + u x A / 2 + u x (u x A) / 12
(+ O(|u|^3), beyond 4th order) with the classical RK4 tableau (Munthe-Kaas 1999); the translation
takes the same stages with plain RK4:
    k1 = A(R_n, t);                           u2 = h k1 / 2
    k2 = dexp^-1(u2, A(R_n Exp(u2), t + h/2)); u3 = h k2 / 2
    k3 = dexp^-1(u3, A(R_n Exp(u3), t + h/2)); u4 = h k3
    k4 = dexp^-1(u4, A(R_n Exp(u4), t + h))
    R_{n+1} = R_n Exp(h (k1 + 2 k2 + 2 k3 + k4) / 6),  p_{n+1} = p_n + h (v1 + 2 v2 + 2 v3 + v4) / 6.
Four field evaluations per step (a guided field costs two network evaluations each). A constant
body or spatial velocity is integrated exactly; the global error is O(h^4) otherwise.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import Tensor

from grasp_bench.methods.api import so3_exp

__all__ = ["SpatialField", "dexp_inv", "rkmk4_step", "rkmk4"]

SpatialField = Callable[[Tensor, Tensor, Tensor], tuple[Tensor, Tensor]]
"""field(R (..., 3, 3), p (..., 3), t (...,)) -> spatial omega_s (..., 3), v (..., 3)."""


def dexp_inv(u: Tensor, a: Tensor) -> Tensor:
    """u' for R = R_n Exp(u) moving with body velocity a, to 4th order: a + u x a / 2 + u x (u x a) / 12."""
    ua = torch.linalg.cross(u, a, dim=-1)
    return a + 0.5 * ua + torch.linalg.cross(u, ua, dim=-1) / 12.0


def _body(field: SpatialField, R: Tensor, p: Tensor, t: float) -> tuple[Tensor, Tensor]:
    omega, v = field(R, p, torch.full(p.shape[:-1], t, dtype=p.dtype, device=p.device))
    return (R.transpose(-1, -2) @ omega[..., None])[..., 0], v


def rkmk4_step(field: SpatialField, R: Tensor, p: Tensor, t: float, h: float) -> tuple[Tensor, Tensor]:
    """One RKMK4 step from (R, p) at time t with step h (see the module docstring)."""
    a1, v1 = _body(field, R, p, t)
    u2 = 0.5 * h * a1
    a2, v2 = _body(field, R @ so3_exp(u2), p + 0.5 * h * v1, t + 0.5 * h)
    k2 = dexp_inv(u2, a2)
    u3 = 0.5 * h * k2
    a3, v3 = _body(field, R @ so3_exp(u3), p + 0.5 * h * v2, t + 0.5 * h)
    k3 = dexp_inv(u3, a3)
    u4 = h * k3
    a4, v4 = _body(field, R @ so3_exp(u4), p + h * v3, t + h)
    k4 = dexp_inv(u4, a4)
    u = h * (a1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0
    return R @ so3_exp(u), p + h * (v1 + 2.0 * v2 + 2.0 * v3 + v4) / 6.0


def rkmk4(field: SpatialField, R: Tensor, p: Tensor, T: int) -> tuple[Tensor, Tensor]:
    """Integrate from t = 0 to 1 in T equal steps (EquiGraspFlow: T = 20, h = 0.05).

    Args:
        field: the spatial velocity field (4 calls per step).
        R: (..., 3, 3) and p: (..., 3), the prior draw.
        T: steps, >= 1.
    Returns:
        R (..., 3, 3), p (..., 3) at t = 1.
    """
    h = 1.0 / T
    for i in range(T):
        R, p = rkmk4_step(field, R, p, i * h, h)
    return R, p
