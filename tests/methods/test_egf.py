"""EquiGraspFlow: the geodesic targets against finite differences, RKMK4 exact on constant fields and
4th order otherwise (against a float64 scipy reference), the encoder's and the sampler's
equivariance (and a non-equivariant network failing the same check), NFE with and without
guidance, and a batch loss that reaches every parameter."""

import numpy as np
import pytest
import torch
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from grasp_bench.bench.core.lie import hat, random_so3
from grasp_bench.methods.egf import rkmk
from grasp_bench.methods.egf.config import EGFConfig
from grasp_bench.methods.egf.encoder import VNDGCNN
from grasp_bench.methods.egf.loss import FlowMatchingLoss, flow_targets
from grasp_bench.methods.egf.model import EGFNet
from grasp_bench.methods.egf.sampler import EGFSampler

from .conftest import rotation_deviation, toy_batch


def _f64(x):
    return torch.as_tensor(x, dtype=torch.float64)


def test_flow_targets_are_the_geodesic_and_its_constant_spatial_velocity():
    g = torch.Generator().manual_seed(0)
    n = 32
    R0, R1 = random_so3(n, generator=g, dtype=torch.float64), random_so3(n, generator=g, dtype=torch.float64)
    p0, p1 = torch.randn(n, 3, generator=g, dtype=torch.float64), torch.randn(n, 3, generator=g, dtype=torch.float64)
    for t, (R, p) in ((0.0, (R0, p0)), (1.0, (R1, p1))):
        Rt, pt, _, _ = flow_targets(R0, p0, R1, p1, torch.full((n,), t, dtype=torch.float64))
        torch.testing.assert_close(Rt, R, atol=1e-9, rtol=0)
        torch.testing.assert_close(pt, p, atol=1e-12, rtol=0)
    delta = 1e-6
    for t in (0.2, 0.7):
        a = flow_targets(R0, p0, R1, p1, torch.full((n,), t, dtype=torch.float64))
        b = flow_targets(R0, p0, R1, p1, torch.full((n,), t + delta, dtype=torch.float64))
        spatial = (b[0] @ a[0].transpose(-1, -2) - torch.eye(3, dtype=torch.float64)) / delta  # ~ hat(omega_s)
        torch.testing.assert_close(spatial, hat(a[2]), atol=1e-5, rtol=0)
        torch.testing.assert_close((b[1] - a[1]) / delta, a[3], atol=1e-6, rtol=0)


@pytest.mark.parametrize("frame", ["body", "spatial"])
def test_rkmk4_is_exact_for_a_constant_velocity(frame):
    g = torch.Generator().manual_seed(1)
    R0, p0 = random_so3(8, generator=g, dtype=torch.float64), torch.randn(8, 3, generator=g, dtype=torch.float64)
    w, v = _f64([0.9, -2.1, 1.4]), _f64([0.3, 0.1, -0.7])

    def field(R, p, t):
        omega = (R @ w) if frame == "body" else w.expand_as(p)  # spatial omega of the field
        return omega, v.expand_as(p)

    R, p = rkmk.rkmk4(field, R0, p0, T=3)
    rot = Rotation.from_rotvec(w.numpy())
    for i in range(8):
        start = Rotation.from_matrix(R0[i].numpy())
        expected = (start * rot) if frame == "body" else (rot * start)
        np.testing.assert_allclose(R[i].numpy(), expected.as_matrix(), atol=1e-12)
    torch.testing.assert_close(p, p0 + v, atol=1e-12, rtol=0)


def _varying_body_field(R, p, t):
    """Body velocity a + t b (non-commuting over time) given as a spatial omega; v = cos(t) c + p / 2."""
    body = _f64([1.0, -0.5, 0.3]) + t[..., None] * _f64([-0.8, 1.2, 2.0])
    return (R @ body[..., None])[..., 0], torch.cos(t)[..., None] * _f64([0.2, -0.4, 1.0]) + 0.5 * p


def _reference(R0: np.ndarray, p0: np.ndarray):
    """float64 scipy solution of the same ODE (quaternion q' = q (0, A) / 2, p' = v) at t = 1."""
    q0 = Rotation.from_matrix(R0).as_quat()  # (x, y, z, w)

    def rhs(t, y):
        x, yq, z, w = y[:4]
        a = np.array([1.0, -0.5, 0.3]) + t * np.array([-0.8, 1.2, 2.0])
        # q * (0, a) for q = (w, [x, y, z])
        vec = w * a + np.cross([x, yq, z], a)
        scal = -np.dot([x, yq, z], a)
        dq = 0.5 * np.array([*vec, scal])
        dp = np.cos(t) * np.array([0.2, -0.4, 1.0]) + 0.5 * y[4:]
        return np.concatenate((dq, dp))

    sol = solve_ivp(rhs, (0.0, 1.0), np.concatenate((q0, p0)), rtol=1e-13, atol=1e-13, method="DOP853")
    y = sol.y[:, -1]
    return Rotation.from_quat(y[:4]).as_matrix(), y[4:]


def _errors(T: int, R0, p0, R_ref, p_ref) -> float:
    R, p = rkmk.rkmk4(_varying_body_field, _f64(R0)[None], _f64(p0)[None], T)
    return float(max(np.abs(R[0].numpy() - R_ref).max(), np.abs(p[0].numpy() - p_ref).max()))


def test_rkmk4_converges_at_fourth_order_and_needs_its_dexp_correction(monkeypatch):
    R0 = Rotation.from_rotvec([0.4, 1.0, -0.2]).as_matrix()
    p0 = np.array([0.5, -1.0, 0.25])
    R_ref, p_ref = _reference(R0, p0)
    coarse, fine = _errors(8, R0, p0, R_ref, p_ref), _errors(16, R0, p0, R_ref, p_ref)
    assert fine < 1e-5 and coarse / fine > 12.0, (coarse, fine)  # 2^4 = 16
    monkeypatch.setattr(rkmk, "dexp_inv", lambda u, a: a)  # classical RK4 on u without dexp^-1: 2nd order
    coarse, fine = _errors(8, R0, p0, R_ref, p_ref), _errors(16, R0, p0, R_ref, p_ref)
    assert coarse / fine < 8.0, (coarse, fine)


def test_encoder_is_equivariant_and_permutation_invariant():
    torch.manual_seed(0)
    enc = VNDGCNN((8, 8, 16), 12, k=6).double()
    g = torch.Generator().manual_seed(0)
    cloud = torch.randn(2, 64, 3, generator=g, dtype=torch.float64) * _f64([3.0, 1.5, 0.5])
    z = enc(cloud)
    assert z.shape == (2, 3, 12) and z.abs().max() > 1e-3
    Q = _f64(Rotation.random(random_state=3).as_matrix())
    torch.testing.assert_close(enc(cloud @ Q.T), Q @ z, atol=1e-10, rtol=1e-10)
    torch.testing.assert_close(enc(cloud[:, torch.randperm(64, generator=g)]), z, atol=1e-10, rtol=1e-10)


def _with_live_invariant_head(sampler: EGFSampler) -> EGFSampler:
    """The invariant head starts at zero; give its last layer weights so that the checks see it."""
    last = sampler.net.field.invariant.net[-1]
    with torch.no_grad():
        last.weight.copy_(0.1 * torch.randn(last.weight.shape, generator=torch.Generator().manual_seed(4)))
    return sampler


def test_sampler_is_equivariant_and_a_non_equivariant_field_is_caught():
    sampler = _with_live_invariant_head(EGFSampler.for_tests())
    assert rotation_deviation(sampler, T=3) < 1e-4

    class Biased(EGFNet):
        """The same field plus a fixed linear velocity: not equivariant."""

        def forward(self, z, R, p, t):
            omega, v = super().forward(z, R, p, t)
            return omega, v + torch.tensor([0.5, 0.0, 0.0])

    broken = EGFSampler(Biased(sampler.config.model), sampler.config)
    broken.net.load_state_dict(sampler.net.state_dict())
    assert rotation_deviation(broken, T=3) > 1e-2


@pytest.mark.parametrize("guidance, per_step", [(2.0, 8), (1.0, 4)])
def test_nfe_counts_four_stages_and_the_unconditional_pass(guidance, per_step):
    sampler = EGFSampler.for_tests()
    sampler.config = sampler.config.with_changes(guidance=guidance)
    from grasp_bench.bench.core.interface import ObjectObservation

    from .conftest import asymmetric_cloud

    with sampler.grad_mode():
        enc = sampler.encode(ObjectObservation("c", asymmetric_cloud()))
        for T in (1, 3):
            assert sampler.sample(enc, n=4, T=T).nfe == per_step * T == sampler.expected_nfe(T)


def test_guided_field_extrapolates_from_the_unconditional_one():
    sampler = EGFSampler.for_tests()
    g = torch.Generator().manual_seed(0)
    R, p, t = random_so3(5, generator=g), torch.randn(5, 3, generator=g), torch.rand(5, generator=g)
    z = torch.randn(3, sampler.config.model.code_channels, generator=g)
    with torch.no_grad():
        guided = sampler.velocity(z, R, p, t)
        cond, uncond = sampler.net(z, R, p, t), sampler.net(torch.zeros_like(z), R, p, t)
    for k in range(2):
        torch.testing.assert_close(guided[k], 2.0 * cond[k] - uncond[k])


def test_batch_loss_is_finite_and_reaches_every_parameter():
    torch.manual_seed(0)
    config = EGFSampler.test_config().with_changes(num_points=32, p_uncond=0.0)
    net = EGFNet(config.model)
    torch.nn.init.normal_(net.field.invariant.net[-1].weight, std=0.1)  # it starts at zero
    out = FlowMatchingLoss(config)(net, toy_batch(), step=0, total_steps=10)
    assert torch.isfinite(out.total) and out.rotation > 0 and out.translation > 0
    out.total.backward()
    for name, param in net.named_parameters():
        assert param.grad is not None and torch.isfinite(param.grad).all() and param.grad.abs().sum() > 0, name


def test_config_round_trips_through_a_dict():
    config = EGFConfig().with_changes(guidance=1.5, field_dims=(8, 8))
    assert EGFConfig.from_dict(config.to_dict()) == config


def test_the_object_code_keeps_the_objects_size():
    """With `keep_size` (the shipped recipe) the code of a cloud scaled by s is s times as long
    (its magnitude is the RMS radius; its direction barely moves); without it, the code has the
    same length whatever the size, as checkpoints trained before the option have it."""
    assert EGFSampler.default_config.model.keep_size
    cloud = torch.randn(1, 64, 3, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    cloud = (cloud - cloud.mean(1, keepdim=True)) * _f64([3.0, 1.5, 0.5])
    for keep_size in (True, False):
        torch.manual_seed(0)
        config = EGFSampler.test_config().model.__class__(
            **{**EGFSampler.test_config().model.__dict__, "keep_size": keep_size})
        net = EGFNet(config).double()
        z, z_big = net.encode(cloud), net.encode(1.3 * cloud)
        assert (z_big.norm() / z.norm()).item() == pytest.approx(1.3 if keep_size else 1.0, rel=1e-9)
        assert torch.nn.functional.cosine_similarity(z_big.flatten(), z.flatten(), dim=0) > 0.99


SHRINK = 0.8


def test_trained_checkpoint_moves_grasps_with_the_objects_size():
    """Scaling a cloud by s = 0.8 moves the mean distance of the grasp centres from the centroid
    by s (within 10 %; a size-blind code gives 1.0), on five embedded objects, for the shipped EGF
    checkpoint (trained with `keep_size`). s < 1 because above it the hand's 8 cm opening changes
    which grasps exist (a 1.3x CellPhone is too wide to grasp across), so the centres need not
    scale with s."""
    from grasp_bench.bench.core import registry
    from grasp_bench.bench.data.manifest import load_manifest
    from grasp_bench.bench.core.interface import ObjectObservation

    checkpoint = registry.find_checkpoint(EGFSampler)
    assert checkpoint is not None, "no shipped EGF checkpoint"
    sampler = EGFSampler.load(checkpoint)
    assert sampler.config.model.keep_size, "the shipped EGF checkpoint is blind to size"
    ratios = []
    for g in load_manifest().open("id")[:5]:
        cloud = np.asarray(g.extras["cloud/points"], dtype=np.float64)
        centre = cloud.mean(0)
        spreads = []
        for s in (1.0, SHRINK):
            observation = ObjectObservation(g.object_id, ((cloud - centre) * s).astype(np.float32))
            with sampler.grad_mode():
                poses = sampler.sample(sampler.encode(observation), n=100, T=sampler.native_T, seed=0).poses
            centres = poses[:, :3, 3] + 0.1 * poses[:, :3, 2]
            spreads.append(np.linalg.norm(centres, axis=1).mean())
        ratios.append(spreads[1] / spreads[0])
    assert all(abs(r / SHRINK - 1.0) <= 0.1 for r in ratios), ratios
