"""GraspMF samplers: interface contract, NFE counting, frames, checkpoints, ablation variants."""

import numpy as np
import pytest
import torch

from grasp_bench.bench.core.errors import CheckpointMissingError, GraspBenchError
from grasp_bench.bench.core.interface import ObjectObservation
from grasp_bench.methods.common.checkpoint import CHECKPOINT_FORMAT, save_checkpoint
from grasp_bench.methods.common.frame import resample_cloud
from grasp_bench.methods.graspmf.sampler import (
    GraspMFGSSampler,
    GraspMFNoSchedSampler,
    GraspMFNoSDFSampler,
    GraspMFSampler,
)

VARIANTS = [GraspMFSampler, GraspMFGSSampler, GraspMFNoSDFSampler, GraspMFNoSchedSampler]


def _observation(offset=(0.0, 0.0, 0.0), n: int = 300) -> ObjectObservation:
    rng = np.random.default_rng(0)
    cloud = 0.05 * rng.normal(size=(n, 3)) + np.asarray(offset)
    return ObjectObservation("blob", cloud.astype(np.float32))


@pytest.fixture(scope="module")
def sampler() -> GraspMFSampler:
    return GraspMFSampler.for_tests()


@pytest.mark.parametrize("T", [1, 2, 5])
def test_sample_shapes_rotations_and_counted_nfe(sampler, T):
    enc = sampler.encode(_observation())
    result = sampler.sample(enc, n=7, T=T, seed=0)
    assert result.nfe == T == sampler.expected_nfe(T)
    poses = result.poses
    assert poses.shape == (7, 4, 4) and poses.dtype == np.float64
    R = poses[:, :3, :3]
    eye = np.broadcast_to(np.eye(3), R.shape)
    np.testing.assert_allclose(R @ R.transpose(0, 2, 1), eye, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    np.testing.assert_array_equal(poses[:, 3], np.broadcast_to([0, 0, 0, 1], (7, 4)))


def test_native_budget_and_class_attributes(sampler):
    assert (sampler.name, sampler.native_T, sampler.nfe_per_step) == ("graspmf", 5, 1)
    assert sampler.needs_checkpoint and sampler.checkpoint_file == "graspmf.pt"
    assert sampler.sample(sampler.encode(_observation()), n=3).nfe == 5


def test_sampling_is_deterministic_per_seed(sampler):
    enc = sampler.encode(_observation())
    a, b = sampler.sample(enc, 5, 3, seed=1).poses, sampler.sample(enc, 5, 3, seed=1).poses
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, sampler.sample(enc, 5, 3, seed=2).poses)


def test_poses_are_in_the_object_frame(sampler):
    """Re-centring makes the samples move exactly with a translated cloud."""
    offset = np.array([0.4, -0.2, 1.0])
    a = sampler.sample(sampler.encode(_observation()), 6, 2, seed=0).poses
    b = sampler.sample(sampler.encode(_observation(offset)), 6, 2, seed=0).poses
    shift = b[:, :3, 3] - a[:, :3, 3]
    np.testing.assert_allclose(shift, np.broadcast_to(offset, (6, 3)), atol=1e-5)
    np.testing.assert_allclose(b[:, :3, :3], a[:, :3, :3], atol=1e-5)


def test_encode_runs_the_encoder_once_and_sample_never(sampler, monkeypatch):
    calls = []
    original = sampler.net.encode
    monkeypatch.setattr(sampler.net, "encode", lambda c: calls.append(c.shape) or original(c))
    enc = sampler.encode(_observation(n=100))
    assert calls == [(1, sampler.config.model.num_points, 3)] and enc.z.ndim == 1
    sampler.sample(enc, 4, 3)
    assert len(calls) == 1


def test_resample_cloud_is_deterministic_and_exact_size():
    cloud = np.arange(30, dtype=np.float32).reshape(10, 3)
    for m in (4, 10, 25):
        out = resample_cloud(cloud, m)
        assert out.shape == (m, 3)
        np.testing.assert_array_equal(out, resample_cloud(cloud, m))
    assert len(np.unique(resample_cloud(cloud, 10), axis=0)) == 10


@pytest.mark.parametrize("cls", VARIANTS)
def test_load_requires_a_checkpoint(cls):
    with pytest.raises(CheckpointMissingError):
        cls.load(None)


@pytest.mark.parametrize("cls", VARIANTS)
def test_checkpoint_round_trip_per_variant(cls, tmp_path):
    small = cls.for_tests()
    path = tmp_path / cls.checkpoint_file
    save_checkpoint(path, method=cls.name, config=small.config, net=small.net, manifest_hash="abc123",
                    step=17, train_seconds=1.5)  # fmt: skip
    data = torch.load(path, weights_only=True)
    assert set(data) == {"format", "method", "weights", "config", "manifest_hash", "step", "train_seconds", "training"}
    assert data["format"] == CHECKPOINT_FORMAT
    assert data["method"] == cls.name and data["step"] == 17
    loaded = cls.load(path)
    assert loaded.config == small.config
    obs = _observation()
    np.testing.assert_allclose(
        loaded.sample(loaded.encode(obs), 4, 2, seed=3).poses,
        small.sample(small.encode(obs), 4, 2, seed=3).poses,
    )
    other = GraspMFGSSampler if cls is not GraspMFGSSampler else GraspMFSampler
    with pytest.raises(GraspBenchError, match="not"):
        other.load(path)


def test_ablation_configs():
    assert GraspMFGSSampler.for_tests().net.pose_head.net[-1].out_features == 9
    assert GraspMFSampler.for_tests().net.pose_head.net[-1].out_features == 12
    assert GraspMFNoSDFSampler.default_config.loss.use_sdf is False
    assert GraspMFNoSchedSampler.default_config.loss.semi_schedule == "constant"
    names = {cls.name for cls in VARIANTS}
    files = {cls.checkpoint_file for cls in VARIANTS}
    assert len(names) == len(files) == 4
    with pytest.raises(GraspBenchError, match="does not exist"):
        GraspMFSampler.load("/nonexistent/graspmf.pt")
