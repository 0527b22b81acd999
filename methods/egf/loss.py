"""EquiGraspFlow's training objective: conditional flow matching on SO(3) x R^3 along the geodesic.

With x0 ~ Haar x N(0, std^2 I) and x1 a successful grasp (normalised frame), t ~ U(0, 1):
    omega_b = log(R0^T R1),  R_t = R0 Exp(t omega_b),  p_t = p0 + t (p1 - p0),
and the target is the constant spatial velocity u = [R0 omega_b, p1 - p0] (R_t omega_b = R0
omega_b). The loss is the mean squared error over the 6 components and all grasps, rotation and
scaled translation weighted equally (the public `MSELoss`). Each object's code is zeroed with
probability p_uncond, which trains the unconditional field of classifier-free guidance.
"""

from __future__ import annotations

import torch
from torch import Tensor

from grasp_bench.methods.api import interpolate, normalise_batch, relative_log, sample_prior
from grasp_bench.methods.egf.config import EGFConfig
from grasp_bench.methods.egf.model import EGFNet

__all__ = ["FlowMatchingOutput", "FlowMatchingLoss", "flow_targets"]


class FlowMatchingOutput:
    """The objective of one batch: `total` (with gradient) and detached parts for the log."""

    def __init__(self, total: Tensor, rotation: Tensor, translation: Tensor) -> None:
        self.total, self.rotation, self.translation = total, rotation, translation

    def log(self) -> dict[str, float]:
        """Detached scalars for logging."""
        return {"loss": float(self.total.detach()), "rot": float(self.rotation), "trans": float(self.translation)}


def flow_targets(R0: Tensor, p0: Tensor, R1: Tensor, p1: Tensor, t: Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    """The interpolant and its velocity.

    Args:
        R0, R1: (..., 3, 3); p0, p1: (..., 3); t: (...,).
    Returns:
        R_t (..., 3, 3), p_t (..., 3), the spatial angular velocity (..., 3) and v (..., 3).
    """
    omega_b, v = relative_log(R0, p0, R1, p1)
    Rt, pt = interpolate(R0, p0, R1, p1, t)
    return Rt, pt, (R0 @ omega_b[..., None])[..., 0], v


class FlowMatchingLoss:
    """Flow matching with classifier-free-guidance dropout on a batch of objects.

    Args:
        config: the variant (its `flow` and `model.scale` are used).
    """

    def __init__(self, config: EGFConfig) -> None:
        self.config = config

    def __call__(self, net: EGFNet, batch: dict[str, Tensor], step: int, total_steps: int) -> FlowMatchingOutput:
        """Loss of one batch: cloud (B, N, 3) and grasps (B, G, 4, 4) in metres, one augmented frame
        per object (`make_loader`'s batch; other keys are ignored). The encoder reads the first
        `num_points` points (a random subset: the loader draws them at random), re-centred on
        their own centroid as the sampler does."""
        cfg = self.config.flow
        cloud = batch["cloud"][:, : self.config.model.num_points]  # the loader's points are a random draw
        nb = normalise_batch({"cloud": cloud, "grasps": batch["grasps"]}, self.config.model.scale,
                             like=next(net.parameters()))  # fmt: skip
        R1, p1 = nb["R1"], nb["p1"]
        B, G = p1.shape[:2]
        z = net.encode(nb["cloud"])  # (B, 3, C_z)
        keep = (torch.rand(B, dtype=p1.dtype, device=p1.device) >= cfg.p_uncond).to(z)
        z = (z * keep[:, None, None])[:, None]  # (B, 1, 3, C_z)
        R0, p0 = sample_prior(B * G, translation_std=cfg.prior_translation_std, dtype=p1.dtype, device=p1.device)
        t = torch.rand(B, G, dtype=p1.dtype, device=p1.device)
        Rt, pt, omega, v = flow_targets(R0.reshape(B, G, 3, 3), p0.reshape(B, G, 3), R1, p1, t)
        omega_hat, v_hat = net(z, Rt, pt, t)
        rot = (omega_hat - omega).pow(2).mean()
        trans = (v_hat - v).pow(2).mean()
        return FlowMatchingOutput(0.5 * (rot + trans), rot.detach(), trans.detach())
