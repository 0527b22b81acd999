"""SE(3) pieces every flow or diffusion sampler on SO(3) x R^3 needs (direct-product group).

A grasp is a pair (R, p) with R (..., 3, 3) and p (..., 3), in the normalised frame. Body
velocities are pairs (omega, v) in so(3) x R^3 (left-trivialised). Time arguments broadcast
against the batch shape `...` (floats or tensors).
"""

from __future__ import annotations

import torch
from torch import Tensor

from grasp_bench.bench.core.lie import random_so3, so3_exp, so3_log

__all__ = ["relative_log", "lie_euler_step", "interpolate", "sample_prior"]


def _time(t: Tensor | float, like: Tensor) -> Tensor:
    """A time argument as a tensor like `like`, with a trailing axis for broadcasting."""
    return torch.as_tensor(t, dtype=like.dtype, device=like.device)[..., None]


def relative_log(R: Tensor, p: Tensor, R1: Tensor, p1: Tensor) -> tuple[Tensor, Tensor]:
    """Left-trivialised logarithm log(H^-1 H1) on the direct product, per factor.

    Args:
        R, R1: (..., 3, 3) rotations.
        p, p1: (..., 3) translations.
    Returns:
        omega (..., 3) = log(R^T R1) and v (..., 3) = p1 - p.
    """
    return so3_log(R.transpose(-1, -2) @ R1), p1 - p


def lie_euler_step(
    R: Tensor, p: Tensor, omega: Tensor, v: Tensor, dt: Tensor | float
) -> tuple[Tensor, Tensor]:
    """One Lie-Euler step H <- H Exp(dt (omega, v)) along a body velocity.

    Args:
        R: (..., 3, 3); p: (..., 3).
        omega, v: (..., 3) rotational and translational velocity.
        dt: scalar or (...,) step length.
    Returns:
        R exp(dt omega) (..., 3, 3) and p + dt v (..., 3).
    """
    dt_ = _time(dt, omega)
    return R @ so3_exp(dt_ * omega), p + dt_ * v


def interpolate(
    R0: Tensor, p0: Tensor, R1: Tensor, p1: Tensor, t: Tensor | float
) -> tuple[Tensor, Tensor]:
    """Geodesic interpolant H_t = Exp_{H0}(t Log_{H0}(H1)).

    Args:
        R0, R1: (..., 3, 3).
        p0, p1: (..., 3).
        t: scalar or (...,).
    Returns:
        R_t (..., 3, 3) = R0 exp(t log(R0^T R1)) and p_t (..., 3) = p0 + t (p1 - p0).
    """
    return lie_euler_step(R0, p0, *relative_log(R0, p0, R1, p1), t)


def sample_prior(
    n: int,
    *,
    generator: torch.Generator | None = None,
    translation_std: float = 1.0,
    dtype: torch.dtype = torch.float32,
    device: torch.device | str | None = None,
) -> tuple[Tensor, Tensor]:
    """Draws from rho_0 = Haar(SO(3)) x N(0, std^2 I_3) in the normalised frame.

    Returns:
        R0 (n, 3, 3) and p0 (n, 3).
    """
    R0 = random_so3(n, generator=generator, dtype=dtype, device=device)
    p0 = translation_std * torch.randn(n, 3, generator=generator, dtype=dtype, device=device)
    return R0, p0
