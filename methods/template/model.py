"""The template's network: a velocity field (omega, v)(H, t | z) on SO(3) x R^3.

The per-object work (`describe`, here the per-axis spread of the normalised cloud) is its own
method, so that `forward` is one network evaluation: the sampler counts those as NFE.
"""

from __future__ import annotations

import torch
from torch import nn

from grasp_bench.methods.api import MLP
from grasp_bench.methods.template.config import TemplateConfig


class TemplateNet(nn.Module):
    """Velocity of a pose (R, p) at time t given the object code z."""

    def __init__(self, config: TemplateConfig) -> None:
        super().__init__()
        self.mlp = MLP(3 + 9 + 3 + 1, config.hidden, 6)

    def describe(self, cloud: torch.Tensor) -> torch.Tensor:
        """(B, N, 3) normalised clouds -> (B, 3) object codes."""
        return cloud.pow(2).mean(-2)

    def forward(self, z: torch.Tensor, R: torch.Tensor, p: torch.Tensor,
                t: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Body angular velocity (..., 3) and linear velocity (..., 3)."""
        out = self.mlp(torch.cat((z.expand(*p.shape[:-1], 3), R.flatten(-2), p, t[..., None]), -1))
        return out[..., :3], out[..., 3:]
