"""BRIDGER's training objective: the three stochastic-interpolant losses (unweighted sum, as in the
public code) on the same t ~ U(0, 1) (clipped) and x_t, plus the clipped-L1 SDF loss; with the
learned source, also the CVAE's loss, and the source samples x0 drawn from the CVAE as it stands
(without gradient)."""

from __future__ import annotations

import torch
from torch import Tensor

from grasp_bench.methods.api import normalise_batch, pose_into_frame, so3_log
from grasp_bench.methods.bridger.config import BridgerConfig
from grasp_bench.methods.bridger.cvae import kl_weight
from grasp_bench.methods.bridger.interpolant import gamma_dot, interpolate, si_losses
from grasp_bench.methods.bridger.model import BridgerNet
from grasp_bench.methods.bridger.source import cloud_radius, sample_source

__all__ = ["InterpolantOutput", "InterpolantLoss", "grasp_coordinates"]


def grasp_coordinates(F: Tensor | None, R: Tensor, p: Tensor) -> Tensor:
    """Poses (..., 3, 3), (..., 3) (normalised data frame) -> [p, log R] (..., 6) in the object
    frame F (..., 3, 3) (None: the data frame)."""
    if F is not None:
        R, p = pose_into_frame(F, R, p)
    return torch.cat((p, so3_log(R)), dim=-1)


class InterpolantOutput:
    """The objective of one batch: `total` (with gradient) and detached parts for the log."""

    def __init__(self, total: Tensor, velocity: Tensor, score: Tensor, drift: Tensor, sdf: Tensor,
                 cvae: Tensor | None = None) -> None:  # fmt: skip
        self.total, self.velocity, self.score, self.drift, self.sdf = total, velocity, score, drift, sdf
        self.cvae = cvae

    def log(self) -> dict[str, float]:
        """Detached scalars for logging (the SI losses are negative at their optimum)."""
        out = {"loss": float(self.total.detach()), "v": float(self.velocity), "s": float(self.score),
               "b": float(self.drift), "sdf": float(self.sdf)}  # fmt: skip
        if self.cvae is not None:
            out["cvae"] = float(self.cvae)
        return out


class InterpolantLoss:
    """The SI losses on a batch of objects with their successful grasps.

    Args:
        config: the variant (its `interpolant` and `model.scale` are used).
    """

    def __init__(self, config: BridgerConfig) -> None:
        self.config = config

    def __call__(self, net: BridgerNet, batch: dict[str, Tensor], step: int, total_steps: int) -> InterpolantOutput:
        """Loss of one batch: cloud (B, N, 3), grasps (B, G, 4, 4), sdf_points (B, S, 3) and
        sdf_values (B, S) in metres, in one augmented frame per object (`make_loader`'s batch)."""
        cfg = self.config.interpolant
        nb = normalise_batch(batch, self.config.model.scale, like=next(net.parameters()))
        R1, p1 = nb["R1"], nb["p1"]
        B, G = p1.shape[:2]
        z, F = net.encode(nb["cloud"])
        x1 = grasp_coordinates(None if F is None else F[:, None], R1, p1)  # (B, G, 6)
        cvae = None
        if cfg.source == "cvae":
            code = z.detach()  # the CVAE fits the encoder's code without shaping it
            _, _, cvae = net.source_model.loss(x1, code[:, None].expand(B, G, code.shape[-1]),
                                               kl_weight(step, self.config.cvae))  # fmt: skip
            with torch.no_grad():
                x0 = net.source_model.sample(code, G)
        else:
            x0 = sample_source(cfg.source, cloud_radius(nb["cloud"]), G, cfg.source_margin)
        t = torch.rand(B, G, dtype=p1.dtype, device=p1.device).clamp(*cfg.t_clip)
        noise = cfg.noise_scale * torch.randn_like(x1)
        xt, dI = interpolate(x0, x1, t, noise)
        v, s, b = net(z[:, None], xt, t)
        lv, ls, lb = (term.mean() for term in si_losses(v, s, b, dI, noise, gamma_dot(t, cfg.gamma_eps)))

        sdf = torch.zeros((), dtype=p1.dtype, device=p1.device)
        if cfg.use_sdf:
            ts = torch.rand(B, dtype=p1.dtype, device=p1.device)
            pred = net.sdf(z, F, nb["sdf_points"], ts)
            lo, hi = cfg.sdf_clip
            sdf = (pred.clamp(lo, hi) - nb["sdf_values"].clamp(lo, hi)).abs().mean()
        total = lv + ls + lb + cfg.sdf_weight * sdf
        if cvae is not None:
            total = total + self.config.cvae.weight * cvae
            cvae = cvae.detach()
        return InterpolantOutput(total, lv.detach(), ls.detach(), lb.detach(), sdf.detach(), cvae)
