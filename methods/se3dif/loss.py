"""SE3Dif's training objective: denoising score matching (`methods.common.score_matching`) with
t ~ U(t_min, 1), sigma = sigma(t), an L1 loss on the score residual (the public code's, scaled by
`score_weight`), plus the clipped-L1 SDF loss on the trunk's point features."""

from __future__ import annotations

import torch
from torch import Tensor

from grasp_bench.methods.api import denoising_score_loss, normalise_batch
from grasp_bench.methods.se3dif.config import SE3DifConfig
from grasp_bench.methods.se3dif.model import EnergyNet

__all__ = ["DenoisingOutput", "DenoisingLoss"]


class DenoisingOutput:
    """The objective of one batch: `total` (with gradient) and detached parts for the log."""

    def __init__(self, total: Tensor, score: Tensor, sdf: Tensor) -> None:
        self.total, self.score, self.sdf = total, score, sdf

    def log(self) -> dict[str, float]:
        """Detached scalars for logging."""
        return {"loss": float(self.total.detach()), "score": float(self.score), "sdf": float(self.sdf)}


class DenoisingLoss:
    """Denoising score matching on a batch of objects with their successful grasps.

    Args:
        config: the variant (its `loss` and `model.scale` are used).
    """

    def __init__(self, config: SE3DifConfig) -> None:
        self.config = config

    def __call__(self, net: EnergyNet, batch: dict[str, Tensor], step: int, total_steps: int) -> DenoisingOutput:
        """Loss of one batch: cloud (B, N, 3), grasps (B, G, 4, 4), sdf_points (B, S, 3) and
        sdf_values (B, S) in metres, in one augmented frame per object (`make_loader`'s batch)."""
        cfg = self.config.loss
        nb = normalise_batch(batch, self.config.model.scale, like=next(net.parameters()))
        R1, p1 = nb["R1"], nb["p1"]
        shape = p1.shape[:-1]  # (B, G)
        z, F = net.encode(nb["cloud"])
        zg, Fg = z[:, None], (None if F is None else F[:, None])

        score = denoising_score_loss(lambda R, p, t_: net(zg, Fg, R, p, t_), R1, p1, cfg.t_min, cfg.perturbation,
                                     cfg.score_weight)  # fmt: skip

        sdf = torch.zeros((), dtype=p1.dtype, device=p1.device)
        if cfg.use_sdf:
            ts = torch.rand(shape[0], dtype=p1.dtype, device=p1.device)
            pred = net.sdf(z, F, nb["sdf_points"], ts)
            lo, hi = cfg.sdf_clip
            sdf = (pred.clamp(lo, hi) - nb["sdf_values"].clamp(lo, hi)).abs().mean()
        total = score + cfg.sdf_weight * sdf
        return DenoisingOutput(total, score.detach(), sdf.detach())
