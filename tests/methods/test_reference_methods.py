"""The reference samplers `oracle` and `prior`."""

import numpy as np
import pytest
from scipy import stats
from scipy.spatial.transform import Rotation

from grasp_bench.bench.testing.contract import contract_observation
from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.core.interface import ObjectObservation
from grasp_bench.methods.oracle import OracleSampler
from grasp_bench.methods.prior import TRANSLATION_STD_M, PriorSampler


def test_oracle_draws_only_reference_grasps():
    obs = contract_observation()
    sampler = OracleSampler.load()
    poses = sampler.sample(sampler.encode(obs), n=200, seed=1).poses
    distances = np.abs(poses[:, None] - obs.reference_grasps[None]).max(axis=(-1, -2))
    assert (distances.min(axis=1) == 0).all()
    assert len({p.tobytes() for p in poses}) == len(obs.reference_grasps)  # all of them, resampled


def test_oracle_without_reference_grasps_is_a_clear_error():
    obs = ObjectObservation("bare", np.zeros((10, 3)))
    with pytest.raises(GraspBenchError, match="bare"):
        OracleSampler.load().encode(obs)


def test_prior_is_haar_times_gaussian_around_the_centroid():
    obs = contract_observation()
    obs = ObjectObservation("shifted", obs.cloud + np.float32([1.0, -2.0, 0.5]))
    sampler = PriorSampler.load()
    poses = sampler.sample(sampler.encode(obs), n=5000, seed=2).poses
    offsets = poses[:, :3, 3] - obs.cloud.mean(axis=0)
    assert np.abs(offsets.mean(axis=0)).max() < 0.01
    np.testing.assert_allclose(offsets.std(axis=0), TRANSLATION_STD_M, rtol=0.05)
    angle = Rotation.from_matrix(poses[:, :3, :3]).magnitude()
    assert stats.kstest(angle, lambda t: (t - np.sin(t)) / np.pi).pvalue > 1e-3


def test_observation_validates_its_inputs():
    with pytest.raises(ValueError, match="N, 3"):
        ObjectObservation("x", np.zeros((4, 2)))
    with pytest.raises(ValueError, match="non-finite"):
        ObjectObservation("x", np.full((4, 3), np.nan))
    with pytest.raises(ValueError, match="M, 4, 4"):
        ObjectObservation("x", np.zeros((4, 3)), reference_grasps=np.zeros((2, 3, 3)))
