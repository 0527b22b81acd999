"""Closed-form flow-map maths: interpolant, average velocity, flow map, sampler loop."""

import pytest
import torch

from grasp_bench.bench.core.interface import NFECounter
from grasp_bench.bench.core.lie import random_so3, so3_exp, so3_geodesic
from grasp_bench.methods.common import se3
from grasp_bench.methods.graspmf import flow

DT = torch.float64


def _poses(n: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return random_so3(n, generator=g, dtype=DT), torch.randn(n, 3, generator=g, dtype=DT)


def _fixed_endpoint(R1: torch.Tensor, p1: torch.Tensor) -> flow.Predictor:
    """An exact semigroup predictor: it always returns the same endpoint."""
    return lambda R, p, s, t: (R1.expand_as(R), p1.expand_as(p))


def _assert_same_pose(a: tuple[torch.Tensor, ...], b: tuple[torch.Tensor, ...], atol=1e-9):
    torch.testing.assert_close(a[0], b[0], atol=atol, rtol=0)
    torch.testing.assert_close(a[1], b[1], atol=atol, rtol=0)


def test_interpolant_endpoints_and_rotation_factor():
    (R0, p0), (R1, p1) = _poses(16, 0), _poses(16, 1)
    _assert_same_pose(se3.interpolate(R0, p0, R1, p1, 0.0), (R0, p0))
    _assert_same_pose(se3.interpolate(R0, p0, R1, p1, 1.0), (R1, p1), atol=1e-8)
    t = torch.rand(16, dtype=DT)
    Rt, pt = se3.interpolate(R0, p0, R1, p1, t)
    torch.testing.assert_close(Rt, so3_geodesic(R0, R1, t))
    torch.testing.assert_close(pt, (1 - t[:, None]) * p0 + t[:, None] * p1)


def test_flow_map_identity_at_equal_times_and_endpoint_at_one():
    (R, p), (R1, p1) = _poses(8, 2), _poses(8, 3)
    s = torch.rand(8, dtype=DT) * 0.9
    _assert_same_pose(flow.flow_map(R, p, R1, p1, s, s), (R, p))
    _assert_same_pose(flow.flow_map(R, p, R1, p1, s, 1.0), (R1, p1), atol=1e-8)


def test_flow_map_semigroup_for_fixed_endpoint():
    (R, p), (R1, p1) = _poses(32, 4), _poses(32, 5)
    s, r, t = torch.sort(torch.rand(3, 32, dtype=DT) * 0.95, dim=0).values
    Rr, pr = flow.flow_map(R, p, R1, p1, s, r)
    composed = flow.flow_map(Rr, pr, R1, p1, r, t)
    _assert_same_pose(composed, flow.flow_map(R, p, R1, p1, s, t), atol=1e-8)


def test_average_velocity_times_interval_is_chord_log():
    (R0, p0), (R1, p1) = _poses(32, 6), _poses(32, 7)
    s = torch.rand(32, dtype=DT) * 0.9
    t = s + (1 - s) * torch.rand(32, dtype=DT)
    Rs, ps = se3.interpolate(R0, p0, R1, p1, s)
    u_rot, u_trans = flow.average_velocity(Rs, ps, R1, p1, s)
    chord = se3.relative_log(Rs, ps, *flow.flow_map(Rs, ps, R1, p1, s, t))
    torch.testing.assert_close((t - s)[:, None] * u_rot, chord[0])
    torch.testing.assert_close((t - s)[:, None] * u_trans, chord[1])
    # Along the geodesic from H0 the velocity to the true endpoint is the constant log(H0^-1 H1).
    v0 = se3.relative_log(R0, p0, R1, p1)
    torch.testing.assert_close(u_rot, v0[0])
    torch.testing.assert_close(u_trans, v0[1])


@pytest.mark.parametrize("T", [1, 2, 3, 5, 10])
def test_sampler_loop_is_partition_invariant_and_counts_nfe(T):
    (R0, p0), (R1, p1) = _poses(10, 8), _poses(10, 9)
    counter = NFECounter()
    predict = counter.wrap(_fixed_endpoint(R1, p1))
    out = flow.sample_flow_map(predict, R0, p0, T)
    assert counter.count == T
    _assert_same_pose(out, (R1, p1))


def test_sampler_loop_T1_is_one_shot_and_passes_partition_times():
    R0, p0 = _poses(4, 10)
    seen = []

    def predict(R, p, s, t):
        seen.append((s.clone(), t.clone()))
        return R @ so3_exp(torch.ones_like(p) * (1 + t[:, None])), p + s[:, None] + 2 * t[:, None]

    one_shot = predict(R0, p0, torch.zeros(4, dtype=DT), torch.ones(4, dtype=DT))
    seen.clear()
    _assert_same_pose(flow.sample_flow_map(predict, R0, p0, 1), one_shot)
    flow.sample_flow_map(predict, R0, p0, 4)
    starts = [float(s[0]) for s, _ in seen[1:]]
    ends = [float(t[0]) for _, t in seen[1:]]
    assert starts == [0.0, 0.25, 0.5, 0.75] and ends == [0.25, 0.5, 0.75, 1.0]
    with pytest.raises(ValueError):
        flow.sample_flow_map(predict, R0, p0, 0)


def test_prior_shapes_and_reproducibility():
    a = se3.sample_prior(64, generator=torch.Generator().manual_seed(0))
    b = se3.sample_prior(64, generator=torch.Generator().manual_seed(0))
    assert a[0].shape == (64, 3, 3) and a[1].shape == (64, 3)
    _assert_same_pose(a, b, atol=0)
    eye = torch.eye(3).expand(64, 3, 3)
    torch.testing.assert_close(a[0].transpose(-1, -2) @ a[0], eye, atol=1e-5, rtol=0)
