"""Annealed Langevin dynamics on SO(3) x R^3 (SE3Dif's `Grasp_AnnealedLD`), for every score-based
method that samples an energy over grasps (SE3Dif, VSIGD).

From the prior Haar(SO(3)) x N(0, I) (normalised units), outer step i = 0..T-1 runs at
phase = (T - i) / T + phase_eps with step c = step_scale * sigma(phase)^2 / sigma(phase_eps)^2, and
`inner_steps` updates
    g = dE/dphi at phi = [p, log R],  delta = -(c / 2) g + sqrt(c) noise_scale xi,
    R <- Exp(delta_R) R,  p <- p + delta_p,
as the public code does (its gradient is taken in the axis-angle coordinates of R and applied as a
left perturbation). Optional noise-free "fit" steps at phase = phase_eps follow. A budget T other
than the native 70 compresses the same schedule into T outer steps (the phases still run from 1
to phase_eps), so the budget sweep measures the method at T, not a truncated run.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch
from torch import Tensor

from grasp_bench.bench.core.lie import so3_exp, so3_log
from grasp_bench.methods.common.noise_schedule import noise_std

__all__ = ["PUBLIC_FIT_STEPS", "LangevinConfig", "Energy", "energy_gradient", "annealed_langevin"]

# The noise-free steps the public sampling and evaluation scripts run after the annealed ones
# (`Grasp_AnnealedLD(..., T=70, T_fit=50)`); the `-fit` variants of SE3Dif and VSIGD use them.
PUBLIC_FIT_STEPS = 50


@dataclass(frozen=True)
class LangevinConfig:
    """Annealed Langevin dynamics (the public `Grasp_AnnealedLD`).

    At outer step i of T: phase = (T - i) / T + phase_eps, step c = step_scale *
    sigma(phase)^2 / sigma(phase_eps)^2, then `inner_steps` updates
    delta = -(c / 2) grad E + sqrt(c) * noise_scale * N(0, I), R <- Exp(delta_R) R, p <- p + delta_p.

    Attributes:
        inner_steps: energy gradients per outer step (the public scripts: 2).
        step_scale: the 1e-3 of the step size.
        phase_eps: the 1e-3 added to the phase.
        noise_scale: the 0.5 on the injected noise.
        fit_steps: noise-free steps at the end (the public T_fit = 50); 0, the default, turns them
            off. When on they count in the NFE.
        fit_step: their fixed step c (public: 0.003).
    """

    inner_steps: int = 2
    step_scale: float = 1e-3
    phase_eps: float = 1e-3
    noise_scale: float = 0.5
    fit_steps: int = 0
    fit_step: float = 0.003

    def __post_init__(self) -> None:
        if self.inner_steps < 1 or self.fit_steps < 0:
            raise ValueError("inner_steps must be >= 1 and fit_steps >= 0")


Energy = Callable[[Tensor, Tensor, Tensor], Tensor]
"""E(R (..., 3, 3), p (..., 3), t (...,)) -> (...,); each call is one network evaluation."""


def energy_gradient(energy: Energy, R: Tensor, p: Tensor, t: Tensor) -> tuple[Tensor, Tensor]:
    """dE/d[log R] (..., 3) and dE/dp (..., 3) at (R, p): one evaluation with its gradient."""
    with torch.enable_grad():
        phi = so3_log(R).detach().requires_grad_(True)
        p_ = p.detach().requires_grad_(True)
        g_rot, g_p = torch.autograd.grad(energy(so3_exp(phi), p_, t).sum(), (phi, p_))
    return g_rot, g_p


def annealed_langevin(
    energy: Energy,
    R: Tensor,
    p: Tensor,
    T: int,
    config: LangevinConfig,
    generator: torch.Generator | None = None,
) -> tuple[Tensor, Tensor]:
    """Runs the sampler from prior draws (R (n, 3, 3), p (n, 3)); returns the final poses.

    NFE = T * inner_steps + fit_steps energy evaluations, each with its gradient.
    """
    if T < 1:
        raise ValueError(f"T must be >= 1, got {T}")
    sigma_end2 = float(noise_std(torch.tensor(config.phase_eps, dtype=torch.float64))) ** 2
    batch = p.shape[:-1]

    def step(R: Tensor, p: Tensor, phase: float, c: float, noise: bool) -> tuple[Tensor, Tensor]:
        t = torch.full(batch, phase, dtype=p.dtype, device=p.device)
        g_rot, g_p = energy_gradient(energy, R, p, t)
        d_rot, d_p = -0.5 * c * g_rot, -0.5 * c * g_p
        if noise:
            xi = torch.randn(*batch, 6, generator=generator, dtype=p.dtype).to(p.device)
            scale = c**0.5 * config.noise_scale
            d_rot, d_p = d_rot + scale * xi[..., 3:], d_p + scale * xi[..., :3]
        return so3_exp(d_rot) @ R, p + d_p

    for i in range(T):
        phase = (T - i) / T + config.phase_eps
        c = config.step_scale * float(noise_std(torch.tensor(phase, dtype=torch.float64))) ** 2 / sigma_end2
        for _ in range(config.inner_steps):
            R, p = step(R, p, phase, c, noise=True)
    for _ in range(config.fit_steps):
        R, p = step(R, p, config.phase_eps, config.fit_step, noise=False)
    return R.detach(), p.detach()
