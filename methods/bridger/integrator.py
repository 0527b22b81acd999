"""BRIDGER's samplers (the public `Grasp_SI` loop, Euler-Maruyama as the public code writes it).

From the source draw x, step k = 1..T runs at t = k / T (clipped to t_clip), with dt = 1 / T, one
network evaluation giving the velocity v, score s and drift b heads, and
    sde_vs (public default):  b~ = v - gamma' gamma (s / gamma) sqrt(2 eps(t)),
                              x <- x + (b~ + w_k eps(t) s / gamma) dt + dt sqrt(2 eps(t)) d xi,
    sde_bs:                   the same update with the drift head b in place of b~,
    ode:                      x <- x + b dt (no score, no noise),
with eps(t) = 1 - t, 1 / gamma clamped to [0, gamma_inv_max], xi ~ N(0, I), the score weight
w_k = score_weight * linspace(first, last, T + 1)[k] (public: 5 x (5 -> 1)), and the noise scaled by
`late_noise` for k > late_fraction * T. As in the public code the noise is scaled by dt, not
sqrt(dt), and the time grid ends at t = 1: at T = 1 the only step runs at t = 0.999, where the
power-3 velocity vanishes, so one step stays near the source (the public loop, kept as it is).
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import Tensor

from grasp_bench.methods.bridger.config import IntegratorConfig, InterpolantConfig
from grasp_bench.methods.bridger.interpolant import gamma, gamma_dot, gamma_inv

__all__ = ["Heads", "integrate"]

Heads = Callable[[Tensor, Tensor], tuple[Tensor, Tensor, Tensor]]
"""heads(x (n, 6), t (n,)) -> velocity, score, drift (n, 6); each call is one network evaluation."""


def integrate(heads: Heads, x: Tensor, T: int, integrator: IntegratorConfig, interpolant: InterpolantConfig,
              generator: torch.Generator | None = None) -> Tensor:  # fmt: skip
    """Transport source samples x (n, 6) to t = 1 in T steps (one `heads` call each).

    Returns:
        (n, 6) coordinates at the end.
    """
    dt = 1.0 / T
    ramp = torch.linspace(*integrator.score_ramp, T + 1).tolist()
    for k in range(1, T + 1):
        t = torch.full(x.shape[:-1], k * dt, dtype=x.dtype, device=x.device).clamp(*interpolant.t_clip)
        v, s, b = heads(x, t)
        if integrator.integrator == "ode":
            x = x + b * dt
            continue
        eps = (1.0 - t)[..., None]
        g, g_dot = gamma(t)[..., None], gamma_dot(t, interpolant.gamma_eps)[..., None]
        score = s * gamma_inv(t, interpolant.gamma_inv_max)[..., None]
        if integrator.integrator == "sde_vs":
            b = v - g_dot * g * score * (2.0 * eps).sqrt()
        w = integrator.score_weight * ramp[k]
        xi = torch.randn(x.shape, generator=generator, dtype=torch.float64).to(x)
        noise = dt * (2.0 * eps).sqrt() * interpolant.noise_scale * xi
        if k > integrator.late_fraction * T:
            noise = integrator.late_noise * noise
        x = x + (b + w * eps * score) * dt + noise
    return x
