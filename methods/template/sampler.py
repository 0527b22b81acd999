"""The template's benchmark plugin: a `TorchSampler` whose class attributes tell the harness
what it is, and whose `encode` / `_sample` turn a cloud into (n, 4, 4) hand poses."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from grasp_bench.methods.api import (ObjectObservation, TorchSampler, from_frame, lie_euler_step,
                                     pose_to_matrix, project_to_so3, resample_cloud, sample_prior,
                                     to_frame)
from grasp_bench.methods.template.config import TemplateConfig
from grasp_bench.methods.template.loss import TemplateLoss
from grasp_bench.methods.template.model import TemplateNet


class TemplateSampler(TorchSampler):
    """Flow matching with Lie-Euler steps; `grasp-bench train` and `load` come from the base."""

    name = "template"  # the entry-point name of a copy
    description = "template: flow matching with Lie-Euler steps (copy methods/template/)"
    native_T = 3
    nfe_per_step = 1
    checkpoint_file = "template.pt"
    default_config = TemplateConfig()

    @classmethod
    def build_network(cls, config: TemplateConfig) -> TemplateNet:
        return TemplateNet(config)

    @classmethod
    def build_loss(cls, config: TemplateConfig) -> TemplateLoss:
        return TemplateLoss(config)

    def encode(self, observation: ObjectObservation) -> tuple[torch.Tensor, torch.Tensor]:
        """Once per object: the object code and the centroid the frame is centred on."""
        cloud = torch.as_tensor(resample_cloud(observation.cloud, self.config.num_points))
        centroid = cloud.mean(0)
        return self.net.describe(to_frame(cloud, centroid, self.config.scale)), centroid

    def _sample(self, encoding: Any, n: int, T: int, seed: int) -> np.ndarray:
        """T Lie-Euler steps from the prior, one network evaluation each."""
        z, centroid = encoding
        R, p = sample_prior(n, generator=torch.Generator().manual_seed(seed),
                            translation_std=self.config.prior_std)
        with torch.no_grad():
            for k in range(T):
                R, p = lie_euler_step(R, p, *self.net(z, R, p, torch.full((n,), k / T)), 1.0 / T)
        p = from_frame(p, centroid, self.config.scale)
        return pose_to_matrix(project_to_so3(R.double()), p.double()).numpy()
