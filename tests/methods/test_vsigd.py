"""VSIGD: the KL term against torch.distributions, the two stages (which parameters each trains),
a rotation-invariant shape latent in the principal mode, and a shape stage that fits."""

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from grasp_bench.methods.vsigd.config import VSIGDConfig
from grasp_bench.methods.vsigd.loss import VSIGDLoss, gaussian_kl, pretrain_steps
from grasp_bench.methods.vsigd.model import VSIGDNet

from .conftest import toy_batch

TINY = VSIGDConfig().with_changes(num_points=64, point_dims=(16, 32), latent_dim=8, decoder_dims=(32,),
                                  embed_dim=16, fourier_dim=8, trunk_dims=(32,), feature_dim=4,
                                  head_dim=32)  # fmt: skip
SHAPE = ("point_mlp", "latent", "sdf_decoder")


def test_kl_matches_torch_distributions():
    g = torch.Generator().manual_seed(0)
    mean = torch.randn(5, 7, generator=g, dtype=torch.float64)
    logvar = torch.randn(5, 7, generator=g, dtype=torch.float64)
    q = torch.distributions.Normal(mean, (0.5 * logvar).exp())
    p = torch.distributions.Normal(torch.zeros_like(mean), torch.full_like(mean, 0.25))
    expected = torch.distributions.kl_divergence(q, p).sum(-1)
    torch.testing.assert_close(gaussian_kl(mean, logvar, 0.25), expected, rtol=1e-12, atol=1e-12)


def _grads(config, step, total=10):
    torch.manual_seed(0)
    net = VSIGDNet(config)
    out = VSIGDLoss(config)(net, toy_batch(), step, total)
    out.total.backward()
    trained = {n.split(".")[0] for n, p in net.named_parameters() if p.grad is not None and p.grad.abs().sum() > 0}
    return out.log(), trained


def test_pretraining_trains_the_shape_stage_alone():
    assert pretrain_steps(TINY, 10) == 3
    log, trained = _grads(TINY, step=2)
    assert log["stage"] == 1 and log["sdf"] > 0 and log["kl"] > 0 and "score" not in log
    assert trained == set(SHAPE)


@pytest.mark.parametrize("freeze", [True, False])
def test_grasp_stage_trains_the_energy_and_the_shape_only_when_unfrozen(freeze):
    log, trained = _grads(TINY.with_changes(freeze_shape=freeze), step=3)
    assert log["stage"] == 2 and log["score"] > 0 and ("sdf" in log) == (not freeze)
    energy = {"keypoints", "embed_t", "trunk", "energy_head"}
    assert energy <= trained
    assert (set(SHAPE) & trained == set()) if freeze else set(SHAPE) <= trained


def test_principal_latent_is_rotation_invariant():
    torch.manual_seed(0)
    net = VSIGDNet(TINY).double()
    x = np.random.default_rng(0).exponential(1.0, size=(64, 3)) * np.array([3.0, 1.5, 0.5])
    cloud = torch.as_tensor(x - x.mean(0))[None]
    base = net.encode(cloud).mean
    for Q in Rotation.random(3, random_state=2).as_matrix():
        torch.testing.assert_close(net.encode(cloud @ torch.as_tensor(Q).T).mean, base, atol=1e-9, rtol=1e-9)
    plain = VSIGDNet(TINY.with_changes(frame="none")).double()
    Q = torch.as_tensor(Rotation.random(random_state=3).as_matrix())
    assert not torch.allclose(plain.encode(cloud @ Q.T).mean, plain.encode(cloud).mean)


def test_shape_stage_fits_one_batch():
    torch.manual_seed(0)
    net = VSIGDNet(TINY)
    loss, batch = VSIGDLoss(TINY), toy_batch()
    opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    history = []
    for step in range(60):
        out = loss(net, batch, step=0, total_steps=100)
        opt.zero_grad()
        out.total.backward()
        opt.step()
        history.append(out.parts["sdf"])
    assert np.mean(history[-6:]) < 0.7 * np.mean(history[:6])
