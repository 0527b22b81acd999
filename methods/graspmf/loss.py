"""Training objective of GraspMF (paper Algorithm 1): flow-matching anchor + semigroup consistency,
with l1 norms per factor, plus the clipped-l1 SDF auxiliary loss.

The residual functions take any endpoint predictor X(R, p, s, t) -> (R1_hat, p1_hat), so they
serve the SO(3) toy as well (with translations held at zero).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

from grasp_bench.methods.api import interpolate, normalise_batch, relative_log, sample_prior
from grasp_bench.methods.graspmf.config import GraspMFConfig, LossConfig
from grasp_bench.methods.graspmf.flow import Predictor, average_velocity, flow_map
from grasp_bench.methods.graspmf.model import GraspMFNet
from grasp_bench.methods.graspmf.time_sampling import (
    sample_anchor_times,
    sample_semigroup_times,
    tail_weight,
)

__all__ = [
    "anchor_residual",
    "semigroup_residual",
    "factor_l1",
    "clipped_l1",
    "semigroup_weight",
    "LossOutput",
    "GraspMFLoss",
]

Residual = tuple[Tensor, Tensor]


def anchor_residual(
    predict: Predictor,
    R0: Tensor,
    p0: Tensor,
    R1: Tensor,
    p1: Tensor,
    t: Tensor,
    min_horizon: float = 0.1,
) -> Residual:
    """Flow-matching anchor residual at the diagonal (eq. cfm_anchor, clamped).

    (log(H_t^-1 H1_hat) - log(H_t^-1 H1)) / max(1 - t, min_horizon) with H1_hat = X(H_t, t, t).

    Args:
        predict: endpoint predictor.
        R0, R1: (..., 3, 3) prior and data rotations.
        p0, p1: (..., 3) prior and data translations.
        t: (...,) anchor times.
    Returns:
        Rotational (..., 3) and translational (..., 3) residuals.
    """
    Rt, pt = interpolate(R0, p0, R1, p1, t)
    eta_hat = relative_log(Rt, pt, *predict(Rt, pt, t, t))
    eta = relative_log(Rt, pt, R1, p1)
    scale = 1.0 / (1.0 - t).clamp_min(min_horizon)[..., None]
    return (eta_hat[0] - eta[0]) * scale, (eta_hat[1] - eta[1]) * scale


def semigroup_residual(
    predict: Predictor,
    R0: Tensor,
    p0: Tensor,
    R1: Tensor,
    p1: Tensor,
    s: Tensor,
    r: Tensor,
    t: Tensor,
    target_bound: float | None = None,
) -> Residual:
    """Semigroup residual u_theta(H_s, s, t) - sg(u~(s, t)) (eqs. tilde_gs, semi_loss).

    H_s is the interpolant at s; the target is the chord velocity of the two-step composition
    H~_r = Phi(H_s, s, r), H~_t = Phi(H~_r, r, t), computed without gradient.

    With `target_bound`, the target is bounded where it asks for an endpoint no data can have:
    the endpoint it implies, Exp_{H_s}((1 - s) u~), keeps its rotation within pi of R_s and its
    translation within a ball of radius `target_bound` (normalised units) about the cloud
    centroid. The target is the network's own extrapolation by (1 - s) / (t - s) (up to 100x), so
    without a bound a drifting prediction feeds a larger target, which it then follows: the
    runaway seen on the plain backbone (the semigroup term from 0.4 to 1e26 within 2000 steps at lr 1e-3). A
    target inside the bounds is left exactly as it is.

    Args:
        predict: endpoint predictor.
        R0, R1: (..., 3, 3).
        p0, p1: (..., 3).
        s, r, t: (...,) with s <= r <= t, s < t, s < 1.
    Returns:
        Rotational (..., 3) and translational (..., 3) residuals (unweighted).
    """
    Rs, ps = interpolate(R0, p0, R1, p1, s)
    with torch.no_grad():
        Rr, pr = flow_map(Rs, ps, *predict(Rs, ps, s, r), s, r)
        Rt, pt = flow_map(Rr, pr, *predict(Rr, pr, r, t), r, t)
        chord = relative_log(Rs, ps, Rt, pt)
        length = (t - s)[..., None]
        target = (chord[0] / length, chord[1] / length)
        if target_bound is not None:
            target = _bounded_target(target, ps, (1.0 - s)[..., None], target_bound)
    u = average_velocity(Rs, ps, *predict(Rs, ps, s, t), s)
    return u[0] - target[0], u[1] - target[1]


def _bounded_target(target: Residual, ps: Tensor, horizon: Tensor, bound: float) -> Residual:
    """Clamp the endpoint a target velocity (..., 3) x 2 implies over `horizon` (..., 1)."""
    omega, v = target
    angle = (horizon * omega).norm(dim=-1, keepdim=True)
    omega = omega * (torch.pi / angle.clamp_min(torch.pi))
    end = ps + horizon * v
    end = end * (bound / end.norm(dim=-1, keepdim=True).clamp_min(bound))
    return omega, (end - ps) / horizon


def factor_l1(
    residual: Residual, rotation_weight: float = 1.0, translation_weight: float = 1.0
) -> Tensor:
    """Per-sample l1 norm on each factor, weighted and summed: (..., 3) x 2 -> (...,)."""
    rot, trans = residual
    return rotation_weight * rot.abs().sum(-1) + translation_weight * trans.abs().sum(-1)


def clipped_l1(pred: Tensor, target: Tensor, clip: tuple[float, float]) -> Tensor:
    """Mean |clip(pred) - clip(target)| (SE3Dif's SDF loss)."""
    return (pred.clamp(*clip) - target.clamp(*clip)).abs().mean()


def semigroup_weight(step: int, total_steps: int, config: LossConfig) -> float:
    """lambda_semi at `step`: linear 0 -> 1 over the warm-up share of training, or constant 1."""
    warmup = config.semi_warmup_fraction * total_steps
    if config.semi_schedule == "constant" or warmup <= 0:
        return 1.0
    return min(1.0, step / warmup)


@dataclass
class LossOutput:
    """The objective of one batch.

    Attributes:
        total: scalar to minimise (with gradient).
        cfm: flow-matching anchor term.
        semi: semigroup term (unweighted by lambda_semi).
        sdf: SDF term (zero when switched off).
        lambda_semi: weight applied to `semi`.
    """

    total: Tensor
    cfm: Tensor
    semi: Tensor
    sdf: Tensor
    lambda_semi: float

    def log(self) -> dict[str, float]:
        """Detached scalars for logging."""
        return {
            "loss": float(self.total.detach()),
            "cfm": float(self.cfm),
            "semi": float(self.semi),
            "sdf": float(self.sdf),
            "lambda_semi": self.lambda_semi,
        }


class GraspMFLoss:
    """Algorithm 1 on a batch of objects with their successful grasps.

    Args:
        config: the variant (its `loss` and `model.scale` are used).
    """

    def __init__(self, config: GraspMFConfig) -> None:
        self.config = config

    def __call__(
        self, net: GraspMFNet, batch: dict[str, Tensor], step: int, total_steps: int
    ) -> LossOutput:
        """Loss of one batch.

        Args:
            net: the network being trained.
            batch: cloud (B, N, 3), grasps (B, G, 4, 4), sdf_points (B, S, 3), sdf_values (B, S)
                in metres, in one (SO(3)-augmented) frame per object, as
                `grasp_bench.bench.data.make_loader` yields them (other keys are ignored);
                re-centring on the cloud centroid (a no-op for that loader) and scaling happen here.
            step: current optimisation step (for the lambda_semi schedule).
            total_steps: planned number of steps.
        Returns:
            LossOutput.
        """
        cfg = self.config.loss
        nb = normalise_batch(batch, self.config.model.scale, like=next(net.parameters()))
        R1, p1 = nb["R1"], nb["p1"]
        shape = p1.shape[:-1]  # (B, G)
        z, F = net.encode(nb["cloud"])  # (B, D_z), (B, 3, 3) or None
        zg, Fg = z[:, None], (None if F is None else F[:, None])

        def predict(R: Tensor, p: Tensor, s: Tensor, t: Tensor) -> tuple[Tensor, Tensor]:
            return net(zg, Fg, R, p, s, t)

        def prior() -> tuple[Tensor, Tensor]:
            std = cfg.prior_translation_std
            R0, p0 = sample_prior(
                shape.numel(), translation_std=std, dtype=p1.dtype, device=p1.device
            )
            return R0.reshape(*shape, 3, 3), p0.reshape(*shape, 3)

        weights = (cfg.rotation_weight, cfg.translation_weight)
        t_cfm = sample_anchor_times(tuple(shape), cfg.cfm_beta, cfg.cfm_uniform_prob, cfg.time_eps)
        R0, p0 = prior()
        res = anchor_residual(predict, R0, p0, R1, p1, t_cfm.to(p1), cfg.min_horizon)
        cfm = factor_l1(res, *weights).mean()

        s, r, t = sample_semigroup_times(tuple(shape), cfg.semi_beta, cfg.time_eps)
        s, r, t = s.to(p1), r.to(p1), t.to(p1)
        R0, p0 = prior()  # an independent draw, as H0_semi in Algorithm 1
        res = semigroup_residual(predict, R0, p0, R1, p1, s, r, t, cfg.semi_target_bound)
        semi = (tail_weight(r, cfg.min_horizon) * factor_l1(res, *weights)).mean()

        sdf = torch.zeros((), dtype=p1.dtype, device=p1.device)
        if cfg.use_sdf:
            ts = torch.rand(shape[0], dtype=p1.dtype, device=p1.device)
            pred = net.sdf(z, F, nb["sdf_points"], ts, ts)
            sdf = clipped_l1(pred, nb["sdf_values"], cfg.sdf_clip)

        lam = semigroup_weight(step, total_steps, cfg)
        total = cfg.lambda_cfm * cfm + lam * semi + cfg.sdf_weight * sdf
        return LossOutput(total, cfm.detach(), semi.detach(), sdf.detach(), lam)

