"""Random Fourier features of a scalar time, followed by Linear + SiLU (Song et al. 2021)."""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn

__all__ = ["GaussianFourierFeatures", "TimeEmbedding"]


class GaussianFourierFeatures(nn.Module):
    """[sin(2 pi t w), cos(2 pi t w)] with fixed weights w ~ N(0, scale^2) (a buffer, not trained).

    Args:
        dim: output size (even).
        scale: standard deviation of the frequencies (SE3Dif uses 30).
        seed: seed of the frequencies, so two models with the same config agree.
    """

    def __init__(self, dim: int, scale: float = 30.0, seed: int = 0) -> None:
        super().__init__()
        if dim % 2:
            raise ValueError(f"dim must be even, got {dim}")
        g = torch.Generator().manual_seed(seed)
        self.register_buffer("weights", torch.randn(dim // 2, generator=g) * scale)

    def forward(self, t: Tensor) -> Tensor:
        """(...,) -> (..., dim)."""
        angles = 2 * math.pi * t[..., None].to(self.weights) * self.weights
        return torch.cat((angles.sin(), angles.cos()), dim=-1)


class TimeEmbedding(nn.Module):
    """Fourier features -> Linear -> SiLU.

    Args:
        dim: output size D.
        fourier_dim: number of Fourier features (even).
        scale: frequency standard deviation.
        seed: seed of the frequencies.
    """

    def __init__(self, dim: int, fourier_dim: int = 32, scale: float = 30.0, seed: int = 0):
        super().__init__()
        self.features = GaussianFourierFeatures(fourier_dim, scale, seed)
        self.proj = nn.Sequential(nn.Linear(fourier_dim, dim), nn.SiLU())

    def forward(self, t: Tensor) -> Tensor:
        """(...,) -> (..., D)."""
        return self.proj(self.features(t))
