"""Denoising score matching on SO(3) x R^3 for energy-based grasp models (SE3Dif, VSIGD).

Per successful grasp H = (R, p): a noise level sigma, eps ~ N(0, I_6), and a perturbed pose H~ in
one of two ways:
* "additive" (SE3Dif's public point-cloud configuration): x = [p, log R] + sigma eps,
  H~ = (Exp x_R, x_p), and the gradient of E is taken with respect to those 6 coordinates;
* "group" (the SE3Dif paper): H~ = (R Exp(sigma eps_R), p + sigma eps_p), the gradient taken with
  respect to a right perturbation of H~ at zero (the Lie gradient).
Either way the gradient of E(H~, t) is regressed onto eps / sigma, so -grad E is the score of the
perturbed data. The gradient is built with `create_graph=True`, so a loss on the residual trains
the energy through its own gradient.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import Tensor

from grasp_bench.bench.core.lie import so3_exp, so3_log
from grasp_bench.methods.common.noise_schedule import noise_std

__all__ = ["PERTURBATIONS", "perturbed_score_residual", "denoising_score_loss"]

PERTURBATIONS = ("additive", "group")


def perturbed_score_residual(
    energy: Callable[[Tensor, Tensor, Tensor], Tensor], R: Tensor, p: Tensor, t: Tensor, sigma: Tensor, eps: Tensor, perturbation: str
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


def denoising_score_loss(energy: Callable[[Tensor, Tensor, Tensor], Tensor], R: Tensor, p: Tensor, t_min: float,
                         perturbation: str, weight: float) -> Tensor:  # fmt: skip
    """The L1 denoising score-matching loss of SE3Dif-style energies (se3dif, vsigd): one time
    t ~ U(t_min, 1) and one noise draw per grasp, the residual at sigma(t) (`noise_schedule`),
    its mean absolute value times `weight` (the public code's 1/10).

    Args:
        energy: E(R, p, t) -> (...,), differentiable.
        R: (B, G, 3, 3) and p: (B, G, 3) successful grasps, normalised frame.
    Returns:
        the scalar loss, with a graph back to the network's parameters.
    """
    shape = p.shape[:-1]
    t = t_min + (1.0 - t_min) * torch.rand(shape, dtype=p.dtype, device=p.device)
    eps = torch.randn(*shape, 6, dtype=p.dtype, device=p.device)
    residual = perturbed_score_residual(energy, R, p, t, noise_std(t), eps, perturbation)
    return weight * residual.abs().mean()
