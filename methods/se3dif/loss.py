"""SE3Dif's training objective: denoising score matching on SO(3) x R^3 plus the SDF loss.

Per successful grasp H = (R, p): a time t ~ U(t_min, 1), sigma = sigma(t), eps ~ N(0, I_6), and a
perturbed pose H~ in one of two ways (`DenoisingLossConfig.perturbation`):
* "additive" (the public point-cloud configuration): x = [p, log R] + sigma eps, H~ = (Exp x_R, x_p),
  and the gradient of E is taken with respect to those 6 coordinates;
* "group" (the paper): H~ = (R Exp(sigma eps_R), p + sigma eps_p), the gradient taken with respect to
  a right perturbation of H~ at zero (the Lie gradient).
Either way the gradient of E(H~, t) is regressed onto eps / sigma with an L1 loss (the public
code's, scaled by `score_weight`), so -grad E is the score of the perturbed data. The gradient
is built with `create_graph=True`, so the loss trains the energy through its own gradient.
"""

from __future__ import annotations

import torch
from torch import Tensor

from grasp_bench.bench.lie import so3_exp, so3_log
from grasp_bench.methods.common.frame import normalise_batch
from grasp_bench.methods.se3dif.config import SE3DifConfig
from grasp_bench.methods.se3dif.model import EnergyNet
from grasp_bench.methods.se3dif.noise import noise_std

__all__ = ["perturbed_score_residual", "DenoisingOutput", "DenoisingLoss"]


def perturbed_score_residual(
    energy, R: Tensor, p: Tensor, t: Tensor, sigma: Tensor, eps: Tensor, perturbation: str
) -> Tensor:
    """grad E(H~, t) - eps / sigma for one noise draw.

    Args:
        energy: E(R, p, t) -> (...,), differentiable.
        R: (..., 3, 3) and p: (..., 3) data poses; t, sigma: (...,); eps: (..., 6) as [p, R].
        perturbation: "additive" or "group" (module docstring).
    Returns:
        (..., 6) residual, with a graph back to the network's parameters.
    """
    scaled = sigma[..., None] * eps
    if perturbation == "additive":
        x = torch.cat((p, so3_log(R)), dim=-1) + scaled
        x = x.detach().requires_grad_(True)
        R_t, p_t = so3_exp(x[..., 3:]), x[..., :3]
        wrt = x
    else:
        delta = torch.zeros_like(scaled, requires_grad=True)
        base_R, base_p = R @ so3_exp(scaled[..., 3:]), p + scaled[..., :3]
        R_t, p_t = base_R @ so3_exp(delta[..., 3:]), base_p + delta[..., :3]
        wrt = delta
    (grad,) = torch.autograd.grad(energy(R_t, p_t, t).sum(), wrt, create_graph=True)
    return grad - eps / sigma[..., None]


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
        param = next(net.parameters())
        keys = ("cloud", "grasps", "sdf_points", "sdf_values")
        nb = normalise_batch({k: batch[k].to(param) for k in keys if k in batch}, self.config.model.scale)
        R1, p1 = nb["R1"], nb["p1"]
        shape = p1.shape[:-1]  # (B, G)
        z, F = net.encode(nb["cloud"])
        zg, Fg = z[:, None], (None if F is None else F[:, None])

        t = cfg.t_min + (1.0 - cfg.t_min) * torch.rand(shape, dtype=p1.dtype, device=p1.device)
        eps = torch.randn(*shape, 6, dtype=p1.dtype, device=p1.device)
        residual = perturbed_score_residual(lambda R, p, t_: net(zg, Fg, R, p, t_), R1, p1, t, noise_std(t), eps,
                                            cfg.perturbation)  # fmt: skip
        score = cfg.score_weight * residual.abs().mean()

        sdf = torch.zeros((), dtype=p1.dtype, device=p1.device)
        if cfg.use_sdf:
            ts = torch.rand(shape[0], dtype=p1.dtype, device=p1.device)
            pred = net.sdf(z, F, nb["sdf_points"], ts)
            lo, hi = cfg.sdf_clip
            sdf = (pred.clamp(lo, hi) - nb["sdf_values"].clamp(lo, hi)).abs().mean()
        total = score + cfg.sdf_weight * sdf
        return DenoisingOutput(total, score.detach(), sdf.detach())
