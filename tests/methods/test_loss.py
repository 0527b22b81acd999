"""Algorithm 1: residuals, time samplers, weights, stop-gradient, and the full batch loss."""

import pytest
import numpy as np
import torch

from grasp_bench.bench.core.lie import random_so3, so3_exp
from grasp_bench.methods.common import VNEncoderConfig
from grasp_bench.methods.common import se3
from grasp_bench.methods.graspmf.config import GraspMFConfig, LossConfig, ModelConfig
from grasp_bench.methods.graspmf.loss import (
    GraspMFLoss,
    anchor_residual,
    clipped_l1,
    factor_l1,
    semigroup_residual,
    semigroup_weight,
)
from grasp_bench.methods.graspmf.model import GraspMFNet
from grasp_bench.methods.graspmf.time_sampling import (
    sample_anchor_times,
    sample_semigroup_times,
    tail_weight,
)

from .conftest import toy_batch

DT = torch.float64
N = 64


def _pairs(seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    R0, R1 = random_so3(N, generator=g, dtype=DT), random_so3(N, generator=g, dtype=DT)
    p0, p1 = torch.randn(2, N, 3, generator=g, dtype=DT)
    return R0, p0, R1, p1


def test_anchor_residual_vanishes_for_the_oracle_and_not_for_the_identity_map():
    R0, p0, R1, p1 = _pairs()
    t = torch.rand(N, dtype=DT)
    oracle = lambda R, p, s, t: (R1, p1)  # noqa: E731 - a test double returning H1 exactly
    rot, trans = anchor_residual(oracle, R0, p0, R1, p1, t)
    assert rot.abs().max() < 1e-8 and trans.abs().max() < 1e-12
    stay = lambda R, p, s, t: (R, p)  # noqa: E731 - predicts zero displacement
    rot, trans = anchor_residual(stay, R0, p0, R1, p1, t)
    # Residual = -log(H_t^-1 H1) / max(1 - t, 0.1) = -(1 - t) log(H0^-1 H1) / max(1 - t, 0.1).
    factor = ((1 - t) / (1 - t).clamp_min(0.1))[:, None]
    torch.testing.assert_close(trans, -factor * (p1 - p0))
    torch.testing.assert_close(rot, -factor * se3.relative_log(R0, p0, R1, p1)[0])


def test_semigroup_residual_vanishes_for_an_exact_semigroup_predictor():
    R0, p0, R1, p1 = _pairs(1)
    s, r, t = (x.to(DT) for x in sample_semigroup_times((N,)))
    fixed = lambda R, p, s, t: (R1, p1)  # noqa: E731
    rot, trans = semigroup_residual(fixed, R0, p0, R1, p1, s, r, t)
    assert rot.abs().max() < 1e-6 and trans.abs().max() < 1e-9
    # A predictor whose endpoint drifts with t breaks the semigroup identity.
    def drift(R, p, s, t):
        return R1 @ so3_exp(t[:, None] * torch.ones_like(p)), p1 + t[:, None]

    rot, trans = semigroup_residual(drift, R0, p0, R1, p1, s, r, t)
    assert rot.abs().mean() > 1e-3 and trans.abs().mean() > 1e-3


def test_semigroup_target_is_under_stop_gradient():
    R0, p0, R1, p1 = _pairs(2)
    s, r, t = (x.to(DT) for x in sample_semigroup_times((N,)))
    theta = torch.tensor(0.7, dtype=DT, requires_grad=True)
    c = torch.randn(N, 3, dtype=DT)
    # Translation endpoint theta * c * (1 + t): the two-step target depends on theta too.
    predict = lambda R, p, s_, t_: (R1, theta * c * (1 + t_[:, None]))  # noqa: E731
    _, trans = semigroup_residual(predict, R0, p0, R1, p1, s, r, t)
    (grad,) = torch.autograd.grad(trans.sum(), theta)
    # With the target frozen only u_theta = (theta c (1 + t) - p_s) / (1 - s) is differentiated.
    expected = (c * ((1 + t) / (1 - s))[:, None]).sum()
    torch.testing.assert_close(grad, expected)


def test_factor_l1_and_clipped_l1():
    rot = torch.tensor([[1.0, -2.0, 0.0]])
    trans = torch.tensor([[0.5, 0.5, -1.0]])
    torch.testing.assert_close(factor_l1((rot, trans), 1.0, 2.0), torch.tensor([7.0]))
    pred, target = torch.tensor([0.0, 5.0, -20.0]), torch.tensor([0.1, 0.7, -11.0])
    # 0.1 apart; both above 0.6 -> 0; both below -10 -> 0.
    torch.testing.assert_close(clipped_l1(pred, target, (-10.0, 0.6)), torch.tensor(0.1 / 3))


def test_anchor_times_range_and_mean():
    torch.manual_seed(0)
    t = sample_anchor_times((20000,))
    assert t.min() >= 1e-2 and t.max() <= 1.0
    # 0.98 * 1.9 / 2.9 + 0.02 * 0.5, rescaled to [0.01, 1].
    assert abs(float(t.mean()) - (0.01 + 0.99 * (0.98 * 1.9 / 2.9 + 0.01))) < 0.01
    u = sample_anchor_times((20000,), uniform_prob=1.0, eps=0.0)
    assert abs(float(u.mean()) - 0.5) < 0.01


def test_semigroup_times_ordering_guards_and_midpoint():
    torch.manual_seed(0)
    eps = 1e-2
    s, r, t = sample_semigroup_times((20000,), eps=eps)
    assert (s <= r).all() and (r <= t).all() and (t <= 1).all() and (s >= 0).all()
    assert (t - s >= eps - 1e-6).all()
    assert s.max() <= 1 - eps and r.max() <= 1 - eps
    torch.testing.assert_close(r, 0.5 * (s + (1 - eps) * t))
    assert abs(float((t - s / (1 - eps)).mean()) - (eps + (1 - eps) * 0.5)) < 0.01


def test_tail_weight_and_lambda_schedule():
    r = torch.tensor([0.0, 0.5, 0.9, 0.95, 0.99])
    torch.testing.assert_close(tail_weight(r), torch.tensor([1.0, 1.0, 1.0, 0.5, 0.1]))
    cfg = LossConfig(semi_warmup_fraction=0.1)
    assert [semigroup_weight(k, 1000, cfg) for k in (0, 50, 100, 500)] == [0.0, 0.5, 1.0, 1.0]
    const = LossConfig(semi_schedule="constant")
    assert semigroup_weight(0, 1000, const) == 1.0
    with pytest.raises(ValueError):
        LossConfig(semi_schedule="cosine")


TINY = ModelConfig(
    num_points=48,
    encoder=VNEncoderConfig(hidden_channels=8, out_channels=4, k=8, num_blocks=1),
    embed_dim=16,
    fourier_dim=8,
    trunk_dims=(32,),
    feature_dim=4,
    head_dims=(32,),
)


@pytest.mark.parametrize("use_sdf", [True, False])
def test_batch_loss_is_finite_and_trains_every_used_parameter(use_sdf):
    torch.manual_seed(0)
    config = GraspMFConfig(model=TINY).with_changes(use_sdf=use_sdf)
    net = GraspMFNet(config.model)
    out = GraspMFLoss(config)(net, toy_batch(), step=3, total_steps=100)
    assert out.lambda_semi == pytest.approx(0.3)
    for value in out.log().values():
        assert torch.isfinite(torch.tensor(value))
    assert out.cfm > 0 and out.semi > 0 and (out.sdf > 0) == use_sdf
    out.total.backward()
    for name, param in net.named_parameters():
        if name.startswith("sdf_head") and not use_sdf:
            assert param.grad is None
        else:
            assert param.grad is not None and torch.isfinite(param.grad).all(), name
    assert any(p.grad.abs().sum() > 0 for n, p in net.named_parameters() if n.startswith("encoder"))


def test_batch_loss_decreases_when_fitting_onetoy_batch():
    """On clouds whose principal frame is well determined (an isotropic toy cloud's frame is
    ambiguous, and training draws it at random, which no fixed batch of grasps can follow)."""
    torch.manual_seed(0)
    config = GraspMFConfig(model=TINY)
    net = GraspMFNet(config.model)
    loss, batch = GraspMFLoss(config), toy_batch()
    rng = np.random.default_rng(0)
    clouds = rng.exponential(1.0, size=(2, 1024, 3)) * np.array([0.04, 0.012, 0.004])
    batch["cloud"] = torch.as_tensor(clouds - clouds.mean(1, keepdims=True) + [0.3, -0.1, 0.2],
                                     dtype=torch.float32)
    opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    first = []
    for step in range(60):
        out = loss(net, batch, step=100, total_steps=100)
        opt.zero_grad()
        out.total.backward()
        opt.step()
        first.append(float(out.cfm) + float(out.sdf))
    assert sum(first[-10:]) < 0.8 * sum(first[:10])


def test_bounded_semigroup_target_leaves_sane_targets_and_caps_runaway_ones():
    R0, p0, R1, p1 = _pairs(3)
    s, r, t = (x.to(DT) for x in sample_semigroup_times((N,)))
    fixed = lambda R, p, s, t: (R1, p1)  # noqa: E731 - endpoints well inside the bound
    plain = semigroup_residual(fixed, R0, p0, R1, p1, s, r, t)
    bounded = semigroup_residual(fixed, R0, p0, R1, p1, s, r, t, target_bound=50.0)
    torch.testing.assert_close(bounded, plain)
    # A predictor that extrapolates to 1e6: the target's implied endpoint is pulled back onto the
    # 4-unit ball, so the residual is what a prediction of 1e6 scores against that endpoint.
    far = lambda R, p, s_, t_: (R1, p1 + 1e6)  # noqa: E731
    _, trans = semigroup_residual(far, R0, p0, R1, p1, s, r, t, target_bound=4.0)
    ps = se3.interpolate(R0, p0, R1, p1, s)[1]
    u = (p1 + 1e6 - ps) / (1 - s)[:, None]
    implied_end = ps + (1 - s)[:, None] * (u - trans)
    torch.testing.assert_close(implied_end.norm(dim=-1), torch.full((N,), 4.0, dtype=DT))
