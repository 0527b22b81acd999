"""Every registered method against every contract check, and the checks against broken samplers."""

import numpy as np
import pytest

from grasp_bench.bench.core import registry
from grasp_bench.bench.testing.contract import CONTRACT_CHECKS, contract_observation, run_contract
from grasp_bench.methods.prior import PriorSampler
from grasp_bench.methods.template.sampler import TemplateSampler


@pytest.mark.parametrize("check", CONTRACT_CHECKS, ids=lambda c: c.__name__)
@pytest.mark.parametrize("method", registry.names())
def test_registered_method_meets_contract(method, check):
    check(registry.load_class(method))


@pytest.mark.parametrize("check", CONTRACT_CHECKS, ids=lambda c: c.__name__)
def test_the_method_template_meets_contract(check):
    check(TemplateSampler)


class _NotRotations(PriorSampler):
    def _sample(self, encoding, n, T, seed):
        poses = super()._sample(encoding, n, T, seed)
        poses[:, :3, :3] *= 1.5
        return poses


class _DeclaresButNeverCalls(PriorSampler):
    nfe_per_step = 1


class _Unseeded(PriorSampler):
    _calls = 0

    def _sample(self, encoding, n, T, seed):
        type(self)._calls += 1
        return super()._sample(encoding, n, T, seed + type(self)._calls)


class _WrongShape(PriorSampler):
    def _sample(self, encoding, n, T, seed):
        return super()._sample(encoding, n + 1, T, seed)


@pytest.mark.parametrize(
    "broken, failing_check",
    [
        (_NotRotations, "check_rotation_validity"),
        (_DeclaresButNeverCalls, "check_nfe_counting"),
        (_Unseeded, "check_seed_determinism"),
        (_WrongShape, "check_shapes_and_dtype"),
    ],
)
def test_contract_catches_broken_samplers(broken, failing_check):
    with pytest.raises(AssertionError, match=failing_check):
        run_contract(broken)


def test_pytest_plugin_fixture(grasp_bench_contract):
    grasp_bench_contract("prior")
    with pytest.raises(AssertionError):
        grasp_bench_contract(_NotRotations)


def test_contract_observation_grasps_straddle_the_box():
    obs = contract_observation()
    centre = obs.reference_grasps[:, :3, 3] + 0.10 * obs.reference_grasps[:, :3, 2]
    assert np.abs(centre[:, :2]).max() < 1e-12  # grasp centres on the box's vertical axis
    closing = obs.reference_grasps[:, :3, 0]
    assert np.allclose(np.abs(closing), [0, 1, 0])  # fingers close across the 4 cm side
