"""BRIDGER: the interpolant and gamma(t) against their closed forms, the SI losses' minimisers, the
heuristic source's geometry, the integrators (one NFE per step, transport of an exact velocity),
the sampler's SO(3)-equivariance in the principal backbone mode, and a batch loss that reaches
every parameter."""

import math

import numpy as np
import pytest
import torch

from grasp_bench.bench.core.interface import ObjectObservation
from grasp_bench.bench.core.lie import so3_exp
from grasp_bench.methods.bridger.config import (
    BridgerConfig,
    BridgerCVAEConfig,
    CVAESourceConfig,
    IntegratorConfig,
    InterpolantConfig,
)
from grasp_bench.methods.bridger.cvae import GraspCVAE, kl_weight
from grasp_bench.methods.bridger.integrator import integrate
from grasp_bench.methods.bridger.interpolant import gamma, gamma_dot, gamma_inv, interpolate, si_losses
from grasp_bench.methods.bridger.loss import InterpolantLoss
from grasp_bench.methods.bridger.model import BridgerNet
from grasp_bench.methods.bridger.sampler import BridgerCVAESampler, BridgerSampler
from grasp_bench.methods.bridger.source import sample_source

from .conftest import asymmetric_cloud, rotation_deviation, toy_batch


def _rand(*shape, seed=0):
    return torch.randn(*shape, generator=torch.Generator().manual_seed(seed), dtype=torch.float64)


def test_interpolant_hits_both_ends_and_matches_its_closed_form():
    x0, x1, z = _rand(10, 6, seed=0), _rand(10, 6, seed=1), 0.3 * _rand(10, 6, seed=2)
    for t, end in ((0.0, x0), (1.0, x1)):
        xt, _ = interpolate(x0, x1, torch.full((10,), t, dtype=torch.float64), z)
        torch.testing.assert_close(xt, end, atol=1e-15, rtol=0)
    t = torch.linspace(0.05, 0.95, 10, dtype=torch.float64)
    xt, dI = interpolate(x0, x1, t, z)
    a = (1 - t[:, None]) ** 3
    torch.testing.assert_close(xt, a * x0 + (1 - a) * x1 + torch.sqrt(2 * t * (1 - t))[:, None] * z)
    delta = 1e-7  # dI is the time derivative of the noise-free part
    plus, _ = interpolate(x0, x1, t + delta, torch.zeros_like(z))
    minus, _ = interpolate(x0, x1, t - delta, torch.zeros_like(z))
    torch.testing.assert_close((plus - minus) / (2 * delta), dI, atol=1e-6, rtol=0)


def test_gamma_and_its_derivative_and_inverse():
    assert float(gamma(torch.tensor(0.5, dtype=torch.float64))) == pytest.approx(math.sqrt(0.5), rel=1e-15)
    assert float(gamma(torch.tensor(0.0))) == 0.0 == float(gamma(torch.tensor(1.0)))
    t = torch.linspace(0.02, 0.98, 25, dtype=torch.float64)
    delta = 1e-7
    numeric = (gamma(t + delta) - gamma(t - delta)) / (2 * delta)
    torch.testing.assert_close(gamma_dot(t, eps=0.0), numeric, atol=1e-6, rtol=0)
    assert (gamma_dot(t, eps=1e-4) - gamma_dot(t, eps=0.0)).abs().max() < 1e-2  # the public eps
    assert float(gamma_inv(torch.tensor(1e-9))) == 200.0
    torch.testing.assert_close(gamma_inv(t), 1 / gamma(t))


def test_si_losses_are_minimised_by_their_targets():
    dI, z, g_dot = _rand(50, 6, seed=3), 0.3 * _rand(50, 6, seed=4), _rand(50, seed=5)
    best = dI, -z, dI + g_dot[:, None] * z
    at_best = si_losses(*best, dI, z, g_dot)
    for k, target in enumerate(best):
        torch.testing.assert_close(at_best[k], -0.5 * target.pow(2).sum(-1))  # min of |x|^2/2 - a.x
        moved = list(best)
        moved[k] = target + 0.1 * _rand(50, 6, seed=6)
        assert (si_losses(*moved, dI, z, g_dot)[k] > at_best[k]).all()


def test_heuristic_source_places_the_gripper_outside_looking_at_the_centre():
    radius = torch.tensor([1.5, 3.0], dtype=torch.float64)
    x = sample_source("heuristic", radius, 100, margin=0.5, generator=torch.Generator().manual_seed(0))
    p, R = x[..., :3], so3_exp(x[..., 3:])
    torch.testing.assert_close(p.norm(dim=-1), (radius + 0.5)[:, None].expand(2, 100))
    approach = R[..., 2]
    torch.testing.assert_close(approach, -p / p.norm(dim=-1, keepdim=True))
    again = sample_source("heuristic", radius, 100, margin=0.5, generator=torch.Generator().manual_seed(0))
    assert torch.equal(x, again)
    gauss = sample_source("gaussian", radius, 2000, generator=torch.Generator().manual_seed(0))
    assert gauss.shape == (2, 2000, 6) and abs(float(gauss.std()) - 1.0) < 0.05


@pytest.mark.parametrize("kind", ["sde_vs", "sde_bs", "ode"])
def test_integrators_transport_an_exact_velocity_to_the_target(kind):
    """Heads that know the answer: v = b = the power-3 velocity of the straight bridge from the start
    x0 to a point c, s = 0, no noise. The Euler sum of 3 (1 - t_k)^2 dt over t_k = k / T misses
    (1 - t)^3's area by O(1 / T), so at T = 40 the end is within 8% of the way from c."""
    x0, c = _rand(20, 6, seed=7), _rand(1, 6, seed=8)
    calls = []

    def heads(x, t):
        calls.append(1)
        v = 3.0 * (1.0 - t)[:, None] ** 2 * (c - x0)
        return v, torch.zeros_like(x), v

    x = integrate(heads, x0.clone(), 40, IntegratorConfig(integrator=kind), InterpolantConfig(noise_scale=0.0))
    assert len(calls) == 40
    expected = sum(3.0 * (1.0 - min(k / 40, 0.999)) ** 2 for k in range(1, 41)) / 40
    torch.testing.assert_close(x, x0 + expected * (c - x0))
    assert ((x - c).norm(dim=-1) < 0.08 * (x0 - c).norm(dim=-1)).all()


@pytest.mark.parametrize("kind", ["sde_vs", "sde_bs", "ode"])
def test_sampler_counts_one_evaluation_per_step(kind):
    sampler = BridgerSampler.for_tests()
    sampler.config = sampler.config.with_changes(integrator=kind)
    with sampler.grad_mode():
        enc = sampler.encode(ObjectObservation("c", asymmetric_cloud()))
        for T in (1, 4):
            assert sampler.sample(enc, n=4, T=T).nfe == T == sampler.expected_nfe(T)


def test_sampler_is_equivariant_in_the_principal_mode_and_not_without_it():
    sampler = BridgerSampler.for_tests()
    assert rotation_deviation(sampler, T=4) < 1e-4
    plain = BridgerSampler.test_config().with_changes(frame="none")
    with torch.random.fork_rng():
        torch.manual_seed(0)
        net = BridgerSampler.build_network(plain)
    assert rotation_deviation(BridgerSampler(net, plain), T=4) > 1e-2


def test_batch_loss_is_finite_and_reaches_every_parameter():
    torch.manual_seed(0)
    config = BridgerSampler.test_config().with_changes(num_points=48)
    net = BridgerNet(config.model)
    out = InterpolantLoss(config)(net, toy_batch(), step=0, total_steps=10)
    assert torch.isfinite(out.total) and out.sdf > 0
    out.total.backward()
    for name, param in net.named_parameters():
        assert param.grad is not None and torch.isfinite(param.grad).all(), name
    assert any(p.grad.abs().sum() > 0 for n, p in net.named_parameters() if n.startswith("encoder"))


def test_config_round_trips_and_rejects_unknown_choices():
    config = BridgerConfig().with_changes(integrator="ode", source="gaussian")
    assert BridgerConfig.from_dict(config.to_dict()) == config
    with pytest.raises(ValueError):
        InterpolantConfig(source="nope")
    with pytest.raises(ValueError, match="BridgerCVAEConfig"):
        BridgerConfig().with_changes(source="cvae")  # the learned source needs its sizes
    assert np.isfinite(config.interpolant.noise_scale)
    cvae = BridgerCVAEConfig().with_changes(latent_dim=8)
    assert BridgerCVAEConfig.from_dict(cvae.to_dict()) == cvae and cvae.interpolant.source == "cvae"
    # The shipped bridger's config, and so its checkpoint and resume identity, has no CVAE part.
    assert "cvae" not in BridgerConfig().to_dict()
    assert BridgerSampler.build_network(BridgerSampler.test_config()).source_model is None


def test_kl_weight_grows_linearly_to_its_ceiling():
    config = CVAESourceConfig(kl_rate=1e-3, kl_max=0.1)
    assert [kl_weight(s, config) for s in (0, 50, 100, 5000)] == [0.0, 0.05, 0.1, 0.1]


def test_cvae_learns_a_conditional_grasp_distribution():
    """Fitted to two clusters of 6-D grasps, one per object code, the CVAE's samples for each
    code lie near that code's cluster: far nearer than N(0, I) draws, and nearer their own
    cluster than the other one."""
    torch.manual_seed(0)
    cvae = GraspCVAE(4, CVAESourceConfig(latent_dim=2, hidden_dim=64))
    codes = torch.eye(4)[:2]  # (2, 4)
    centres = torch.tensor([[1.0, 0.0, 0.0, 0.3, 0.0, 0.0], [-1.0, 0.5, 0.0, 0.0, -0.3, 0.0]])
    data = centres[:, None] + 0.05 * torch.randn(2, 64, 6)
    optimiser = torch.optim.Adam(cvae.parameters(), lr=3e-3)
    for step in range(600):
        _, _, loss = cvae.loss(data, codes[:, None].expand(2, 64, 4), beta=min(0.1, 1e-3 * step))
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
    with torch.no_grad():
        samples = cvae.sample(codes, 200, generator=torch.Generator().manual_seed(1))  # (2, 200, 6)
    assert samples.shape == (2, 200, 6)
    own = (samples - centres[:, None]).norm(dim=-1).mean(-1)
    other = (samples - centres.flip(0)[:, None]).norm(dim=-1).mean(-1)
    gaussian = (torch.randn(2, 200, 6) - centres[:, None]).norm(dim=-1).mean(-1)
    assert (own < 0.3).all() and (own < 0.25 * gaussian).all() and (own < 0.25 * other).all()


def test_cvae_variant_loss_trains_the_source_without_shaping_the_encoder():
    """Same draws, CVAE weight 1 or 0: the encoder's gradient is the same (the CVAE reads the
    code detached), the CVAE's own gradient is not."""
    config = BridgerCVAESampler.test_config().with_changes(num_points=48)
    torch.manual_seed(0)
    net = BridgerCVAESampler.build_network(config)
    grads = {}
    for weight in (1.0, 0.0):
        net.zero_grad(set_to_none=True)
        torch.manual_seed(1)
        out = InterpolantLoss(config.with_changes(weight=weight))(net, toy_batch(), step=10, total_steps=10)
        assert torch.isfinite(out.total) and out.log()["cvae"] > 0
        out.total.backward()
        grads[weight] = {n: None if p.grad is None else p.grad.clone() for n, p in net.named_parameters()}
    encoder = [n for n in grads[1.0] if n.startswith("encoder.")]
    source = [n for n in grads[1.0] if n.startswith("source_model.")]
    assert encoder and all(torch.equal(grads[1.0][n], grads[0.0][n]) for n in encoder)
    assert all(grads[1.0][n].abs().sum() > 0 for n in source)
    assert all(grads[0.0][n] is None or grads[0.0][n].abs().sum() == 0 for n in source)


def test_cvae_variant_is_equivariant_and_counts_only_the_interpolant_steps():
    sampler = BridgerCVAESampler.for_tests()
    assert rotation_deviation(sampler, T=4) < 1e-4
    with sampler.grad_mode():
        enc = sampler.encode(ObjectObservation("c", asymmetric_cloud()))
        first = sampler.sample(enc, n=6, T=3, seed=2)
        assert first.nfe == 3 == sampler.expected_nfe(3)
        assert np.array_equal(first.poses, sampler.sample(enc, n=6, T=3, seed=2).poses)
