"""GraspMF training: a short run writes a loadable checkpoint; an interrupted run resumes exactly."""

from pathlib import Path

import pytest
import torch

from grasp_bench.bench.data.build import BuildConfig, ObjectSpec, build_dataset
from grasp_bench.bench.errors import GraspBenchError
from grasp_bench.methods.common import VNEncoderConfig
from grasp_bench.methods.graspmf import loss as loss_module
from grasp_bench.methods.graspmf.checkpoint import load_checkpoint
from grasp_bench.methods.graspmf.config import GraspMFConfig
from grasp_bench.methods.graspmf.sampler import GraspMFSampler
from grasp_bench.methods.graspmf.train import TrainConfig, state_path, train_graspmf

SMALL = GraspMFConfig().with_changes(
    num_points=128, encoder=VNEncoderConfig(hidden_channels=8, out_channels=8, k=8, num_blocks=1),
    embed_dim=16, fourier_dim=8, trunk_dims=(32,), feature_dim=4, head_dims=(64,),
)
TRAIN = TrainConfig(steps=6, objects_per_batch=1, grasps_per_object=8, cloud_points=128, sdf_points=64,
                    save_every=3, threads=1)


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("train_data")
    config = BuildConfig(seed=3, candidates=16, sdf_points=128, views=1, view_points=32)
    build_dataset(out, config, progress=False,
                  specs=[ObjectSpec("CellPhone", 0, "train"), ObjectSpec("Book", 0, "train")])
    return out


def test_training_writes_a_checkpoint_the_sampler_loads(data, tmp_path):
    ckpt = train_graspmf(SMALL, tmp_path / "graspmf.pt", data, TRAIN, seed=0, progress=False)
    net, meta = load_checkpoint(ckpt)
    assert meta["step"] == 6 and meta["manifest_hash"] and meta["config"] == SMALL
    sampler = GraspMFSampler.load(ckpt)
    assert sampler.config == SMALL


def test_interrupted_training_resumes_to_the_same_weights(data, tmp_path, monkeypatch):
    straight = train_graspmf(SMALL, tmp_path / "a" / "graspmf.pt", data, TRAIN, seed=0, progress=False)

    calls = {"n": 0}
    original = loss_module.GraspMFLoss.__call__

    def crash_at_step_5(self, net, batch, step, total):
        calls["n"] += 1
        if step == 4:
            raise KeyboardInterrupt
        return original(self, net, batch, step, total)

    out = tmp_path / "b" / "graspmf.pt"
    monkeypatch.setattr(loss_module.GraspMFLoss, "__call__", crash_at_step_5)
    with pytest.raises(KeyboardInterrupt):
        train_graspmf(SMALL, out, data, TRAIN, seed=0, progress=False)
    assert torch.load(state_path(out), weights_only=False)["step"] == 3 and not out.exists()
    monkeypatch.setattr(loss_module.GraspMFLoss, "__call__", original)
    resumed = train_graspmf(SMALL, out, data, TRAIN, seed=0, progress=False)
    a, b = load_checkpoint(straight)[0].state_dict(), load_checkpoint(resumed)[0].state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_a_state_from_other_settings_is_refused_unless_fresh(data, tmp_path):
    out = tmp_path / "graspmf.pt"
    first = load_checkpoint(train_graspmf(SMALL, out, data, TRAIN, seed=0, progress=False))[0].state_dict()
    with pytest.raises(GraspBenchError, match="--fresh"):
        train_graspmf(SMALL, out, data, TRAIN, seed=1, progress=False)
    other = train_graspmf(SMALL, out, data, TRAIN, seed=1, resume=False, progress=False)
    other = load_checkpoint(other)[0].state_dict()
    assert not all(torch.equal(first[k], other[k]) for k in first)
