"""The noise schedule of SE3Dif-style denoising score matching and annealed Langevin sampling.

sigma(t) = sqrt((0.5^(2t) - 1) / (2 ln 0.5)) for t in (0, 1] (the public code's marginal std of a
variance-exploding SDE with half-life 0.5): sigma(1e-5) = 0.0032, sigma(1e-3) = 0.0316,
sigma(1) = 0.7355, in the x8 normalised units (9 cm of translation, 0.74 rad of rotation at t = 1).
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

__all__ = ["noise_std"]

_LOG_HALF = math.log(0.5)


def noise_std(t: Tensor | float) -> Tensor:
    """sigma(t), elementwise: (...,) -> (...,)."""
    t = torch.as_tensor(t, dtype=torch.get_default_dtype() if not torch.is_tensor(t) else t.dtype)
    return torch.sqrt((torch.pow(0.5, 2.0 * t) - 1.0) / (2.0 * _LOG_HALF))
