"""Data-parallel training (`methods.common.distributed`): two gloo processes, each on one half of
every batch, give the same per-step losses and the same weights as one process taking the two
shards in turn; a layout that does not divide the batch stops before training, in one line."""

import dataclasses
import importlib
from pathlib import Path

import pytest
import torch

from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.core.interface import TrainOptions
from grasp_bench.methods.common import distributed
from grasp_bench.methods.common.checkpoint import read_checkpoint
from grasp_bench.methods.common.trainer import TrainConfig, TrainingRun, state_path, train
from grasp_bench.methods.graspmf.sampler import GraspMFSampler

CONFIG = GraspMFSampler.test_config()
TRAIN = TrainConfig(steps=3, objects_per_batch=2, grasps_per_object=8, cloud_points=128, sdf_points=64,
                    save_every=2, threads=1)  # fmt: skip


def record_training(folder: Path, data: Path, shards: int | None = None) -> None:
    """Train the tiny run into `folder`; every loss call's (step, loss) goes to
    `folder/losses-RANK.pt`, in the order this process made them."""
    losses = []

    def build_loss():
        loss = GraspMFSampler.build_loss(CONFIG)

        def recorded(net, batch, step, total_steps):
            out = loss(net, batch, step, total_steps)
            losses.append((step, float(out.total.detach())))
            return out

        return recorded

    run = TrainingRun("graspmf", CONFIG, lambda: GraspMFSampler.build_network(CONFIG), build_loss)
    options = TrainOptions(out=folder / "graspmf.pt", data=data, progress=False, shards=shards)
    train(run, TRAIN, options)
    torch.save(losses, folder / f"losses-{distributed.rank()}.pt")


def _importable(monkeypatch):
    """This module under a name the spawned processes can import (they get this sys.path)."""
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parent))
    return importlib.import_module(Path(__file__).stem)


def test_two_processes_train_what_one_process_trains_in_two_shards(train_data, tmp_path, monkeypatch):
    module = _importable(monkeypatch)
    one, two = tmp_path / "one", tmp_path / "two"
    one.mkdir(), two.mkdir()
    record_training(one, train_data, shards=2)
    distributed.launch(module.record_training, (two, train_data), 2)

    single = torch.load(one / "losses-0.pt")  # step 0 shard 0, step 0 shard 1, step 1 shard 0, ...
    ranks = [torch.load(two / f"losses-{r}.pt") for r in range(2)]
    assert [s for s, _ in single] == [0, 0, 1, 1, 2, 2] and all(len(r) == 3 for r in ranks)
    for step in range(3):
        for r in range(2):
            assert ranks[r][step][0] == step
            assert ranks[r][step][1] == pytest.approx(single[2 * step + r][1], abs=1e-6)
    assert single[0][1] != single[1][1]  # the two halves are different objects and noise
    a, b = read_checkpoint(one / "graspmf.pt").weights, read_checkpoint(two / "graspmf.pt").weights
    assert a.keys() == b.keys() and all(torch.allclose(a[k], b[k], atol=1e-6, rtol=0) for k in a)
    # only rank 0 wrote the run's files, and the two layouts are one run: the same identity
    assert sorted(p.name for p in two.iterdir()) == ["graspmf.pt", "graspmf.state.pt", "losses-0.pt", "losses-1.pt"]
    identity = torch.load(state_path(two / "graspmf.pt"), weights_only=True)["identity"]
    assert identity == torch.load(state_path(one / "graspmf.pt"), weights_only=True)["identity"]
    assert identity["data_parallel"] == 2


def test_one_shard_is_the_plain_run(train_data, tmp_path):
    """`shards=1` is the default world of one: the plain run, its losses and its identity."""
    for name, shards in (("one", 1), ("plain", None)):
        (tmp_path / name).mkdir()
        record_training(tmp_path / name, train_data, shards=shards)
    assert torch.load(tmp_path / "one" / "losses-0.pt") == torch.load(tmp_path / "plain" / "losses-0.pt")
    assert "data_parallel" not in torch.load(state_path(tmp_path / "one" / "graspmf.pt"), weights_only=True)["identity"]


def test_a_layout_that_does_not_divide_the_batch_stops_before_training(train_data, tmp_path, monkeypatch, capsys):
    from grasp_bench.bench import cli

    out = tmp_path / "graspmf.pt"
    code = cli.main(["train", "graspmf", "--train-set", "embedded", "--data-parallel", "3", "--out", str(out),
                     "--no-progress"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and err == "grasp-bench: error: --objects-per-batch 2 is not divisible by the world size 3\n"
    assert cli.main(["train", "graspmf", "--train-set", "embedded", "--data-parallel", "0", "--out", str(out)]) == 2
    assert "--data-parallel and --shards must be >= 1" in capsys.readouterr().err
    assert not tmp_path.exists() or list(tmp_path.iterdir()) == []

    options = TrainOptions(out=out, data=train_data, progress=False, shards=3)
    with pytest.raises(GraspBenchError, match="^--objects-per-batch 2 is not divisible by --shards 3$"):
        GraspMFSampler.train(options, config=CONFIG, train_config=TRAIN)
    monkeypatch.setenv("WORLD_SIZE", "3")  # as torchrun --nproc-per-node 3 sets it
    with pytest.raises(GraspBenchError, match="^--objects-per-batch 2 is not divisible by the world size 3$"):
        GraspMFSampler.train(dataclasses.replace(options, shards=None), config=CONFIG, train_config=TRAIN)
    assert list(tmp_path.iterdir()) == []


def test_nccl_needs_cuda():
    if torch.cuda.is_available():
        pytest.skip("this torch sees a CUDA device")
    with pytest.raises(GraspBenchError, match="use --device cpu"):
        distributed.backend("cuda")
    assert distributed.backend("cpu") == "gloo"
