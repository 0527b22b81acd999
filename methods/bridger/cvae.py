"""BRIDGER's learned source: a conditional VAE over 6-D grasp coordinates x = [p, log R].

The public grasp code (`pcl_cvae` in `clear-nus/bridger_grasp`) trains a CVAE on the grasps first and
then bridges from its samples to the data. Here it is a small module of the BRIDGER network:

* encoder q(w | x, z): Linear -> ELU -> Linear -> ELU -> Linear to the mean and the softplus
  standard deviation (clamped, as in the public `NormalMLP`) of a Gaussian latent w;
* decoder x(w, z): Linear -> LayerNorm -> ReLU -> Linear -> LayerNorm -> ReLU -> Linear;
* loss: the reconstruction's mean squared error plus beta times the KL divergence to N(0, I),
  beta growing linearly per step up to a ceiling (the public schedule);
* a source sample is the decoder at w ~ N(0, I).

Both read the object code z (the grasp coordinates are in the object frame, so the source is
SO(3)-equivariant like the rest of the sampler). The CVAE reads z without gradient: it is fitted
to the encoder's code without shaping it, as the public CVAE (which has its own encoder) leaves
the interpolant's encoder alone.
"""

from __future__ import annotations

import torch
import torch.nn.functional as nnf
from torch import Tensor, nn

from grasp_bench.methods.bridger.config import CVAESourceConfig

__all__ = ["GraspCVAE", "kl_weight"]


def kl_weight(step: int, config: CVAESourceConfig) -> float:
    """beta at optimisation step `step`: kl_rate * step, capped at kl_max."""
    return min(config.kl_max, config.kl_rate * step)


class GraspCVAE(nn.Module):
    """A conditional VAE over (..., 6) grasp coordinates given (..., D_z) object codes.

    Args:
        code_dim: D_z, the size of the object code.
        config: sizes and the loss settings.
    """

    def __init__(self, code_dim: int, config: CVAESourceConfig) -> None:
        super().__init__()
        self.config = config
        h, w = config.hidden_dim, config.latent_dim
        self.encoder = nn.Sequential(nn.Linear(6 + code_dim, h), nn.ELU(), nn.Linear(h, h), nn.ELU(),
                                     nn.Linear(h, 2 * w))  # fmt: skip
        self.decoder = nn.Sequential(nn.Linear(w + code_dim, h), nn.LayerNorm(h), nn.ReLU(), nn.Linear(h, h),
                                     nn.LayerNorm(h), nn.ReLU(), nn.Linear(h, 6))  # fmt: skip

    def posterior(self, x: Tensor, z: Tensor) -> tuple[Tensor, Tensor]:
        """Mean and standard deviation (..., W) of q(w | x, z); x (..., 6), z (..., D_z)."""
        mean, raw = self.encoder(torch.cat((x, z), dim=-1)).chunk(2, dim=-1)
        return mean, nnf.softplus(raw).clamp(*self.config.std_clip)

    def decode(self, w: Tensor, z: Tensor) -> Tensor:
        """Grasp coordinates (..., 6) of latents w (..., W) for object codes z (..., D_z)."""
        return self.decoder(torch.cat((w, z), dim=-1))

    def loss(self, x: Tensor, z: Tensor, beta: float) -> tuple[Tensor, Tensor, Tensor]:
        """Mean reconstruction MSE, mean KL to N(0, I), and their weighted sum rec + beta KL.

        Args:
            x: (..., 6) data grasp coordinates; z: (..., D_z) object codes (detached by the caller
                when the CVAE must not train the encoder).
        """
        mean, std = self.posterior(x, z)
        w = mean + std * torch.randn_like(std)
        rec = (self.decode(w, z) - x).pow(2).sum(-1).mean()
        kl = 0.5 * (mean.pow(2) + std.pow(2) - 1.0 - 2.0 * std.log()).sum(-1).mean()
        return rec, kl, rec + beta * kl

    def sample(self, z: Tensor, n: int, generator: torch.Generator | None = None) -> Tensor:
        """n source samples per object: z (B, D_z) -> (B, n, 6), latents w ~ N(0, I).

        `generator` (a CPU generator) seeds the latents for sampling; None (training) uses
        torch's global RNG.
        """
        B = z.shape[0]
        w = torch.randn(B, n, self.config.latent_dim, generator=generator, dtype=torch.float32)
        w = w.to(device=z.device, dtype=z.dtype)
        return self.decode(w, z[:, None].expand(B, n, z.shape[-1]))
