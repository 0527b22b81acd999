"""Metrics: EMD against a brute-force assignment, symmetry option, success summary, latency."""

import itertools

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment
from scipy.spatial.transform import Rotation

from grasp_bench.bench.runner import metrics


def _poses(n, seed):
    rng = np.random.default_rng(seed)
    H = np.tile(np.eye(4), (n, 1, 1))
    H[:, :3, :3] = Rotation.random(n, random_state=seed).as_matrix()
    H[:, :3, 3] = rng.normal(scale=0.05, size=(n, 3))
    return H


def _reference_cost(a, b, lam=0.1):
    rel = Rotation.from_matrix(np.swapaxes(a[:, None, :3, :3], -1, -2) @ b[None, :, :3, :3])
    angle = rel.magnitude().reshape(len(a), len(b))
    return angle + lam * np.linalg.norm(a[:, None, :3, 3] - b[None, :, :3, 3], axis=-1)


def test_cost_matrix_matches_scipy():
    a, b = _poses(7, 0), _poses(5, 1)
    np.testing.assert_allclose(metrics.grasp_cost_matrix(a, b), _reference_cost(a, b), atol=1e-9)


def test_emd_equals_the_optimal_assignment_for_equal_sizes():
    a, b = _poses(6, 2), _poses(6, 3)
    cost = _reference_cost(a, b)
    brute = min(cost[range(6), list(p)].mean() for p in itertools.permutations(range(6)))
    rows, cols = linear_sum_assignment(cost)
    assert metrics.emd(a, b) == pytest.approx(brute, abs=1e-9)
    assert metrics.emd(a, b) == pytest.approx(cost[rows, cols].mean(), abs=1e-9)


def test_emd_is_zero_for_identical_sets_and_grows_with_a_shift():
    a = _poses(20, 4)
    shifted = a.copy()
    shifted[:, :3, 3] += [0.1, 0.0, 0.0]
    assert metrics.emd(a, a) == pytest.approx(0.0, abs=1e-12)
    assert metrics.emd(a, shifted) == pytest.approx(0.1 * 0.1, abs=1e-9)  # lam * 10 cm


def test_symmetry_option_forgives_the_180_degree_flip():
    a = _poses(10, 5)
    flipped = a @ np.diag([-1.0, -1.0, 1.0, 1.0])
    np.testing.assert_allclose(metrics.grasp_cost_matrix(a, flipped).diagonal(), np.pi, atol=1e-6)
    assert metrics.emd(a, flipped) > 0.5
    assert metrics.emd(a, flipped, symmetric=True) == pytest.approx(0.0, abs=1e-6)


def test_gt_floor_is_small_for_a_large_pool_and_positive():
    pool = _poses(50, 6)
    floor = metrics.gt_emd_floor(pool, n=50, seed=0)
    assert 0.0 < floor < metrics.emd(pool, _poses(50, 7))


def test_emd_rejects_empty_sets():
    with pytest.raises(ValueError):
        metrics.emd(np.zeros((0, 4, 4)), _poses(3, 0))


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_an_emd_that_cannot_be_computed_is_nan_never_zero(bad):
    truth = _poses(8, 1)
    truth[:3] = bad  # a ground truth with NaN/inf poses: the solver would call the problem infeasible, cost 0
    assert np.isnan(metrics.emd(_poses(8, 0), truth))
    assert np.isnan(metrics.gt_emd_floor(truth, n=8, seed=0))


def test_success_summary():
    s = metrics.summarize_success([1.0, 0.5, 0.0, 0.5])
    assert (s.mean, s.n_objects) == (0.5, 4)
    assert s.std == pytest.approx(np.std([1.0, 0.5, 0.0, 0.5]))
    assert 0.0 <= s.ci_low < 0.5 < s.ci_high <= 1.0
    assert np.isnan(metrics.summarize_success([]).mean)


def test_latency_counts_calls_and_reports_threads():
    calls = []
    stats = metrics.measure_latency(lambda: calls.append(1), warmup=3, repeats=5)
    assert len(calls) == 8 and stats.repeats == 5 and stats.torch_threads >= 1
    assert stats.median_ms >= 0 and stats.iqr_ms >= 0


def test_slow_calls_warm_up_for_a_bounded_time(monkeypatch):
    """Past `warmup_seconds` (and at least MIN_WARMUP calls) the warm-up stops early."""
    clock = [0.0]
    monkeypatch.setattr(metrics.time, "perf_counter", lambda: clock[0])

    def slow_call():
        clock[0] += 1.5  # each call "takes" 1.5 s
        calls.append(1)

    calls = []
    stats = metrics.measure_latency(slow_call, warmup=10, repeats=3, warmup_seconds=2.0)
    assert len(calls) == metrics.MIN_WARMUP + 3 and stats.median_ms == pytest.approx(1500.0)
    calls.clear()
    metrics.measure_latency(slow_call, warmup=1, repeats=1, warmup_seconds=2.0)
    assert len(calls) == 2  # never more warm-up calls than asked for


def test_pareto_front_keeps_only_undominated_points():
    from grasp_bench.reports.plots import pareto_front

    latency = np.array([10.0, 20.0, 5.0, 40.0, 20.0])
    score = np.array([50.0, 40.0, 30.0, 90.0, 60.0])
    assert pareto_front(latency, score).tolist() == [2, 0, 4, 3]
