"""`LangevinSampler`: the sampling half every energy-based method shares (SE3Dif, VSIGD).

A subclass supplies what `TorchSampler` asks for (config, network, loss, `encode` returning an
`ObjectCode`) and `frame_scale`; this base runs annealed Langevin dynamics
(`methods.common.langevin`) on the network's energy from the seeded Haar x N(0, I) prior, with
the NFE its `LangevinConfig` implies.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import torch

from grasp_bench.methods.common.frame import ObjectCode, poses_in_metres
from grasp_bench.methods.common.langevin import annealed_langevin
from grasp_bench.methods.common.se3 import sample_prior
from grasp_bench.methods.common.torch_sampler import TorchSampler

__all__ = ["LangevinSampler"]


class LangevinSampler(TorchSampler):
    """Annealed Langevin on `self.net(z, F, R, p, t)` (an energy); `self.config.langevin` sets it.

    Class attributes: the public SE3Dif budget (native T = 70, 2 energy gradients per step) and
    autograd on while sampling.
    """

    native_T: ClassVar[int] = 70
    nfe_per_step: ClassVar[int] = 2
    needs_grad: ClassVar[bool] = True
    report_budgets: ClassVar[tuple[int, ...]] = (1, 5)

    @property
    def frame_scale(self) -> float:
        """Scale of the method's normalised frame (poses are sampled in it)."""
        raise NotImplementedError

    def expected_nfe(self, T: int) -> int:
        langevin = self.config.langevin
        return T * langevin.inner_steps + langevin.fit_steps

    def _sample(self, encoding: ObjectCode, n: int, T: int, seed: int) -> np.ndarray:
        """Prior draw (seeded) -> annealed Langevin -> poses in the object frame, (n, 4, 4)."""
        generator = torch.Generator().manual_seed(seed)
        R0, p0 = sample_prior(n, generator=generator)
        R, p = annealed_langevin(
            lambda R, p, t: self.net(encoding.z, encoding.frame, R, p, t),
            R0.to(self.device), p0.to(self.device), T, self.config.langevin, generator,
        )  # fmt: skip
        return poses_in_metres(R, p, encoding.centroid, self.frame_scale)
