"""Time samplers of Algorithm 1 (paper Sec. Implementation Details, after Protein-RMF).

They draw from torch's global generator (seed it with `torch.manual_seed` for reproducibility).
"""

from __future__ import annotations

import torch
from torch import Tensor

__all__ = ["rescale", "sample_anchor_times", "sample_semigroup_times", "tail_weight"]


def rescale(u: Tensor, low: float, high: float = 1.0) -> Tensor:
    """Affine map of [0, 1] onto [low, high]."""
    return low + (high - low) * u


def _beta(shape: tuple[int, ...], a: float, b: float) -> Tensor:
    return torch.distributions.Beta(torch.tensor(float(a)), torch.tensor(float(b))).sample(shape)


def sample_anchor_times(
    shape: tuple[int, ...],
    beta: tuple[float, float] = (1.9, 1.0),
    uniform_prob: float = 0.02,
    eps: float = 1e-2,
) -> Tensor:
    """Anchor time t ~ (1 - q) Beta(a, b) + q U[0, 1], rescaled to [eps, 1].

    Returns:
        (*shape,) float32 times.
    """
    u = torch.where(torch.rand(shape) < uniform_prob, torch.rand(shape), _beta(shape, *beta))
    return rescale(u, eps)


def sample_semigroup_times(
    shape: tuple[int, ...], beta: tuple[float, float] = (1.5, 1.5), eps: float = 1e-2
) -> tuple[Tensor, Tensor, Tensor]:
    """Interval-first time triplet s <= r <= t.

    The chord t - s ~ Beta(a, b) rescaled to [eps, 1]; s ~ U[0, 1 - (t - s)]; r = (s + t) / 2;
    then s and r are scaled by (1 - eps), a guard on the 1 / (1 - s) of the average velocity.

    Returns:
        s, r, t, each (*shape,) float32, with t - s >= eps and s, r <= 1 - eps.
    """
    length = rescale(_beta(shape, *beta), eps)
    s = torch.rand(shape) * (1.0 - length)
    t = (s + length).clamp_max(1.0)
    r = 0.5 * (s + t)
    return s * (1.0 - eps), r * (1.0 - eps), t


def tail_weight(r: Tensor, min_horizon: float = 0.1) -> Tensor:
    """w(r) = (1 - r) / max(1 - r, min_horizon): 1 up to r = 1 - min_horizon, then -> 0."""
    horizon = 1.0 - r
    return horizon / horizon.clamp_min(min_horizon)
