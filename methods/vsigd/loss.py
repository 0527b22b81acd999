"""VSIGD's two-stage objective within the shared step budget.

Steps [0, pretrain_steps): the shape stage alone, a beta-VAE on the SDF,
    L = |clip(SDF(x | z)) - clip(sdf(x))|_1 + kl_weight KL(q(z | cloud) || N(0, latent_std^2 I)),
    z ~ q(z | cloud) (reparameterised).
Steps [pretrain_steps, total): denoising score matching (`methods.common.score_matching`, as in
SE3Dif) of the grasp energy conditioned on the latent mean, which is detached when the shape stage
is frozen (else its loss keeps training it alongside).
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

from grasp_bench.methods.api import denoising_score_loss, normalise_batch
from grasp_bench.methods.vsigd.config import VSIGDConfig
from grasp_bench.methods.vsigd.model import ShapeCode, VSIGDNet

__all__ = ["gaussian_kl", "pretrain_steps", "VSIGDOutput", "VSIGDLoss"]


def gaussian_kl(mean: Tensor, logvar: Tensor, prior_std: float) -> Tensor:
    """KL(N(mean, exp(logvar)) || N(0, prior_std^2)) summed over the last axis: (..., L) -> (...,)."""
    var, prior_var = logvar.exp(), prior_std**2
    return 0.5 * ((var + mean.pow(2)) / prior_var - 1.0 - logvar + math.log(prior_var)).sum(-1)


def pretrain_steps(config: VSIGDConfig, total_steps: int) -> int:
    """How many of `total_steps` train the shape stage alone."""
    return round(config.stages.pretrain_fraction * total_steps)


class VSIGDOutput:
    """The objective of one batch: `total` (with gradient) and detached parts for the log."""

    def __init__(self, total: Tensor, parts: dict[str, float]) -> None:
        self.total, self.parts = total, parts

    def log(self) -> dict[str, float]:
        return {"loss": float(self.total.detach()), **self.parts}


class VSIGDLoss:
    """The stage of `step` on a batch of objects (cloud, grasps, sdf_points, sdf_values)."""

    def __init__(self, config: VSIGDConfig) -> None:
        self.config = config

    def _shape_loss(self, net: VSIGDNet, code: ShapeCode, nb: dict[str, Tensor]) -> tuple[Tensor, Tensor]:
        shape = self.config.shape
        z = code.mean + torch.randn_like(code.mean) * (0.5 * code.logvar).exp()
        lo, hi = self.config.stages.sdf_clip
        pred = net.decode_sdf(z, code.frame, nb["sdf_points"])
        sdf = (pred.clamp(lo, hi) - nb["sdf_values"].clamp(lo, hi)).abs().mean()
        kl = gaussian_kl(code.mean, code.logvar, shape.latent_std).mean()
        return sdf, kl

    def __call__(self, net: VSIGDNet, batch: dict[str, Tensor], step: int, total_steps: int) -> VSIGDOutput:
        stages = self.config.stages
        param = next(net.parameters())
        nb = normalise_batch(batch, self.config.shape.scale, like=param)
        code = net.encode(nb["cloud"])
        pretraining = step < pretrain_steps(self.config, total_steps)
        total = torch.zeros((), dtype=param.dtype, device=param.device)
        parts: dict[str, float] = {"stage": 1.0 if pretraining else 2.0}
        if pretraining or not stages.freeze_shape:
            sdf, kl = self._shape_loss(net, code, nb)
            total = total + sdf + self.config.shape.kl_weight * kl
            parts.update(sdf=float(sdf.detach()), kl=float(kl.detach()))
        if not pretraining:
            R1, p1 = nb["R1"], nb["p1"]
            z = code.mean.detach() if stages.freeze_shape else code.mean
            F = code.frame
            zg, Fg = z[:, None], (None if F is None else F[:, None])
            score = denoising_score_loss(lambda R, p, t_: net(zg, Fg, R, p, t_), R1, p1, stages.t_min,
                                         stages.perturbation, stages.score_weight)  # fmt: skip
            total = total + score
            parts["score"] = float(score.detach())
        return VSIGDOutput(total, parts)
