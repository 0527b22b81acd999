"""The template's training objective: flow matching on the geodesic interpolant, whose target
body velocity is log(H0^-1 H1)."""

from __future__ import annotations

from typing import Any

import torch

from grasp_bench.methods.api import interpolate, normalise_batch, relative_log, sample_prior
from grasp_bench.methods.template.config import TemplateConfig
from grasp_bench.methods.template.model import TemplateNet


class TemplateLoss:
    """`loss(net, batch, step, total_steps)` -> a scalar tensor, as the shared trainer calls it.

    `batch` holds `cloud` and `grasps` in metres (one random rotation per object);
    `normalise_batch` maps them into the x`scale` frame about the cloud centroid.
    """

    def __init__(self, config: TemplateConfig) -> None:
        self.config = config

    def __call__(self, net: TemplateNet, batch: dict[str, Any], step: int,
                 total_steps: int) -> torch.Tensor:
        nb = normalise_batch({k: batch[k] for k in ("cloud", "grasps")}, self.config.scale)
        shape = nb["p1"].shape[:-1]
        R0, p0 = sample_prior(shape.numel(), translation_std=self.config.prior_std)
        R0, p0 = R0.reshape(*shape, 3, 3), p0.reshape(*shape, 3)
        t = torch.rand(shape)
        Rt, pt = interpolate(R0, p0, nb["R1"], nb["p1"], t)
        omega, v = relative_log(R0, p0, nb["R1"], nb["p1"])
        w, u = net(net.describe(nb["cloud"])[:, None], Rt, pt, t)
        return (w - omega).pow(2).mean() + (u - v).pow(2).mean()
