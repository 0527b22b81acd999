"""SE3Dif: the noise schedule against its closed form, the score residual against analytic
energies (both perturbations), the Langevin sampler's direction, NFE and determinism, the
energy's SO(3) invariance in the principal backbone mode, and a batch loss that trains."""

import math

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from grasp_bench.bench.core.interface import ObjectObservation
from grasp_bench.bench.core.lie import random_so3, so3_angle, so3_log
from grasp_bench.methods.common import VNEncoderConfig
from grasp_bench.methods.common.langevin import LangevinConfig, annealed_langevin
from grasp_bench.methods.common.noise_schedule import noise_std
from grasp_bench.methods.common.score_matching import perturbed_score_residual
from grasp_bench.methods.se3dif.config import SE3DifConfig
from grasp_bench.methods.se3dif.loss import DenoisingLoss
from grasp_bench.methods.se3dif.model import EnergyNet
from grasp_bench.methods.se3dif.sampler import SE3DifSampler

from .conftest import toy_batch

TINY = SE3DifConfig().with_changes(num_points=64, encoder=VNEncoderConfig(hidden_channels=8, out_channels=8, k=8,
                                   num_blocks=1), embed_dim=16, fourier_dim=8, trunk_dims=(32,), feature_dim=4,
                                   head_dim=32)  # fmt: skip


@pytest.mark.parametrize("t, expected", [(1e-5, 0.0032), (1e-3, 0.0316), (0.5, 0.601), (1.0, 0.7355)])
def test_noise_schedule_matches_its_closed_form(t, expected):
    closed = math.sqrt((0.5 ** (2 * t) - 1) / (2 * math.log(0.5)))
    assert float(noise_std(torch.tensor(t, dtype=torch.float64))) == pytest.approx(closed, rel=1e-12)
    assert closed == pytest.approx(expected, abs=6e-4)


@pytest.mark.parametrize("perturbation", ["additive", "group"])
def test_score_residual_vanishes_for_the_exact_gaussian_energy(perturbation):
    """E = |[p - p_data, log(R_data^T R)]|^2 / (2 sigma^2) has gradient eps / sigma at the perturbed
    pose in both coordinate systems, so the residual is zero; a scaled energy's is not."""
    g = torch.Generator().manual_seed(0)
    n = 64
    R1, p1 = random_so3(n, generator=g, dtype=torch.float64), torch.randn(n, 3, generator=g, dtype=torch.float64)
    t = torch.rand(n, generator=g, dtype=torch.float64) * 0.9 + 0.05
    sigma, eps = noise_std(t), torch.randn(n, 6, generator=g, dtype=torch.float64)

    def energy(scale):
        def E(R, p, t_):
            if perturbation == "additive":
                rot = so3_log(R) - so3_log(R1)
            else:
                rot = so3_log(R1.transpose(-1, -2) @ R)
            return scale * ((p - p1).pow(2).sum(-1) + rot.pow(2).sum(-1)) / (2 * noise_std(t_) ** 2)
        return E

    # keep the perturbed rotations inside the injectivity radius of log for the additive check
    if perturbation == "additive":
        keep = (so3_angle(R1) < 2.0) & ((so3_log(R1) + sigma[:, None] * eps[:, 3:]).norm(dim=-1) < 3.0)
        R1, p1, t, sigma, eps = R1[keep], p1[keep], t[keep], sigma[keep], eps[keep]
    exact = perturbed_score_residual(energy(1.0), R1, p1, t, sigma, eps, perturbation)
    assert exact.abs().max() < 1e-8
    wrong = perturbed_score_residual(energy(2.0), R1, p1, t, sigma, eps, perturbation)
    assert torch.allclose(wrong, eps / sigma[:, None], atol=1e-8)


def _quadratic_energy(p_star, k, calls):
    """E = k/2 (|p - p*|^2 + |log R|^2): minimum at (I, p*)."""
    def E(R, p, t):
        calls.append(1)
        return 0.5 * k * ((p - p_star).pow(2).sum(-1) + so3_log(R).pow(2).sum(-1))
    return E


def test_langevin_descends_the_energy_counts_its_calls_and_is_seeded():
    p_star = torch.tensor([0.5, -1.0, 0.25])
    calls = []
    config = LangevinConfig()
    g = torch.Generator().manual_seed(1)
    R0, p0 = random_so3(400, generator=g), torch.randn(400, 3, generator=g)
    R, p = annealed_langevin(_quadratic_energy(p_star, 4.0, calls), R0, p0, 70, config, torch.Generator().manual_seed(2))
    assert len(calls) == 70 * config.inner_steps
    # stationary spread of this sampler at k = 4: 0.5 sqrt(c) noise on a c / 2 drift -> std 0.25
    assert (p.mean(0) - p_star).norm() < 0.05
    assert 0.15 < float(p.std(0).mean()) < 0.35
    assert float(so3_angle(R).mean()) < 0.6 < float(so3_angle(R0).mean())
    again = annealed_langevin(_quadratic_energy(p_star, 4.0, []), R0, p0, 70, config, torch.Generator().manual_seed(2))
    assert torch.equal(again[1], p)
    fit = LangevinConfig(fit_steps=5)
    calls.clear()
    annealed_langevin(_quadratic_energy(p_star, 4.0, calls), R0[:3], p0[:3], 4, fit, torch.Generator().manual_seed(2))
    assert len(calls) == 4 * fit.inner_steps + 5


def test_sampler_counts_fit_steps_in_its_nfe():
    sampler = SE3DifSampler.for_tests()
    cloud = np.random.default_rng(0).normal(scale=0.05, size=(300, 3)).astype(np.float32)
    enc = sampler.encode(ObjectObservation("blob", cloud))
    assert sampler.sample(enc, n=4, T=3).nfe == 6 == sampler.expected_nfe(3)
    sampler.config = sampler.config.with_changes(fit_steps=5)
    with sampler.grad_mode():
        assert sampler.sample(enc, n=4, T=3).nfe == 11 == sampler.expected_nfe(3)


def test_principal_energy_is_invariant_to_rotating_object_and_grasp_together():
    torch.manual_seed(0)
    net = EnergyNet(TINY.model).double()
    x = np.random.default_rng(0).exponential(1.0, size=(64, 3)) * np.array([3.0, 1.5, 0.5])
    cloud = torch.as_tensor(x - x.mean(0))[None]
    g = torch.Generator().manual_seed(0)
    R, p = random_so3(5, generator=g, dtype=torch.float64), torch.randn(5, 3, generator=g, dtype=torch.float64)
    t = torch.full((5,), 0.3, dtype=torch.float64)
    z, F = net.encode(cloud)
    base = net(z, F, R, p, t)
    for Q in Rotation.random(3, random_state=1).as_matrix():
        Q = torch.as_tensor(Q)
        z2, F2 = net.encode(cloud @ Q.T)
        torch.testing.assert_close(net(z2, F2, Q @ R, p @ Q.T, t), base, atol=1e-9, rtol=1e-9)
    assert not torch.allclose(net(z, F, R[[1, 2, 3, 4, 0]], p, t), base)


@pytest.mark.parametrize("perturbation", ["additive", "group"])
def test_batch_loss_is_finite_and_trains_every_parameter(perturbation):
    torch.manual_seed(0)
    config = TINY.with_changes(perturbation=perturbation)
    net = EnergyNet(config.model)
    out = DenoisingLoss(config)(net, toy_batch(), step=0, total_steps=10)
    assert out.score > 0 and out.sdf > 0 and torch.isfinite(out.total)
    out.total.backward()
    for name, param in net.named_parameters():
        if name == "energy_head.3.bias":  # a constant offset of the energy has no gradient
            assert param.grad is None
        else:
            assert param.grad is not None and torch.isfinite(param.grad).all(), name
    assert any(p.grad.abs().sum() > 0 for n, p in net.named_parameters() if n.startswith("encoder"))


def test_batch_loss_decreases_when_fitting_one_batch():
    torch.manual_seed(0)
    net = EnergyNet(TINY.model)
    loss, batch = DenoisingLoss(TINY), toy_batch()
    opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    history = []
    for step in range(80):
        torch.manual_seed(step % 4)  # the same four noise draws over and over: a fit, not a trend
        out = loss(net, batch, step, 80)
        opt.zero_grad()
        out.total.backward()
        opt.step()
        history.append(float(out.total.detach()))
    assert np.mean(history[-8:]) < 0.8 * np.mean(history[:8])
