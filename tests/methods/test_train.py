"""GraspMF training through the shared trainer: a short run writes a loadable checkpoint; an
interrupted run resumes exactly; a state from other settings is refused."""

import dataclasses

import pytest
import torch

from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.core.interface import TrainOptions
from grasp_bench.methods.common import VNEncoderConfig
from grasp_bench.methods.common.checkpoint import read_checkpoint
from grasp_bench.methods.common.trainer import TrainConfig, kept_checkpoint_path, state_path
from grasp_bench.methods.graspmf import loss as loss_module
from grasp_bench.methods.graspmf.config import GraspMFConfig
from grasp_bench.methods.graspmf.sampler import GraspMFSampler

SMALL = GraspMFConfig().with_changes(
    num_points=128, encoder=VNEncoderConfig(hidden_channels=8, out_channels=8, k=8, num_blocks=1),
    embed_dim=16, fourier_dim=8, trunk_dims=(32,), feature_dim=4, head_dims=(64,),
)
TRAIN = TrainConfig(steps=6, objects_per_batch=1, grasps_per_object=8, cloud_points=128, sdf_points=64,
                    save_every=3, threads=1)


def _train(data, out, seed=0, resume=True):
    options = TrainOptions(out=out, data=data, seed=seed, resume=resume, progress=False)
    return GraspMFSampler.train(options, config=SMALL, train_config=TRAIN)


def _weights(path):
    return read_checkpoint(path).weights


def _interrupted(monkeypatch, at: int, train) -> None:
    """Run `train()` with Ctrl-C arriving in the loss of the step with 0-based index `at`."""
    original = loss_module.GraspMFLoss.__call__

    def interrupt(self, net, batch, step, total):
        if step == at:
            raise KeyboardInterrupt
        return original(self, net, batch, step, total)

    monkeypatch.setattr(loss_module.GraspMFLoss, "__call__", interrupt)
    with pytest.raises(KeyboardInterrupt):
        train()
    monkeypatch.setattr(loss_module.GraspMFLoss, "__call__", original)


def test_training_writes_a_checkpoint_the_sampler_loads(train_data, tmp_path):
    ckpt = _train(train_data, tmp_path / "graspmf.pt")
    meta = read_checkpoint(ckpt)
    assert meta.step == 6 and meta.manifest_hash and meta.method == "graspmf"
    assert GraspMFConfig.from_dict(meta.config) == SMALL and meta.train_seconds > 0
    sampler = GraspMFSampler.load(ckpt)
    assert sampler.config == SMALL


def test_interrupted_training_resumes_to_the_same_weights(train_data, tmp_path, monkeypatch):
    straight = _train(train_data, tmp_path / "a" / "graspmf.pt")

    out = tmp_path / "b" / "graspmf.pt"
    _interrupted(monkeypatch, 4, lambda: _train(train_data, out))
    # saved on the interrupt: the 4 steps done, not only the 3 of the last periodic save
    assert torch.load(state_path(out), weights_only=True)["step"] == 4 and not out.exists()
    resumed = _train(train_data, out)
    a, b = _weights(straight), _weights(resumed)
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_a_run_interrupted_before_its_first_periodic_save_resumes(train_data, tmp_path, monkeypatch):
    """The state is saved on Ctrl-C / SIGTERM too, so a run shorter than `save_every` resumes."""
    config = dataclasses.replace(TRAIN, save_every=100)  # longer than the run
    straight = GraspMFSampler.train(TrainOptions(out=tmp_path / "a" / "graspmf.pt", data=train_data,
                                                 progress=False), config=SMALL, train_config=config)
    out = tmp_path / "b" / "graspmf.pt"
    options = TrainOptions(out=out, data=train_data, progress=False)
    _interrupted(monkeypatch, 2, lambda: GraspMFSampler.train(options, config=SMALL, train_config=config))
    assert torch.load(state_path(out), weights_only=True)["step"] == 2
    resumed = GraspMFSampler.train(options, config=SMALL, train_config=config)
    a, b = _weights(straight), _weights(resumed)
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_a_state_from_other_settings_is_refused_unless_fresh(train_data, tmp_path):
    out = tmp_path / "graspmf.pt"
    first = _weights(_train(train_data, out))
    with pytest.raises(GraspBenchError, match="--fresh"):
        _train(train_data, out, seed=1)
    other = _weights(_train(train_data, out, seed=1, resume=False))
    assert not all(torch.equal(first[k], other[k]) for k in first)


def test_a_state_from_other_kernels_resumes_only_when_asked_and_records_the_change(train_data, tmp_path,
                                                                                  monkeypatch):
    """A run carried to another CPU: refused with the way out named; with `across_kernels` it goes
    on under the new kernels, its state and checkpoints say at which step they changed, and its
    next resume on that CPU needs no flag."""
    from grasp_bench.methods.common import trainer

    out = tmp_path / "graspmf.pt"
    options = TrainOptions(out=out, data=train_data, progress=False)
    _interrupted(monkeypatch, 2, lambda: GraspMFSampler.train(options, config=SMALL, train_config=TRAIN))
    made_under = torch.load(state_path(out), weights_only=True)["identity"]["kernels"]
    monkeypatch.setattr(trainer, "numerics_key", lambda: "native:another CPU")
    with pytest.raises(GraspBenchError, match=r"\(kernels differ\) \(made under kernels .* or go on under these "
                                              r"with --resume-across-kernels\)"):
        GraspMFSampler.train(options, config=SMALL, train_config=TRAIN)
    across = dataclasses.replace(options, across_kernels=True)
    _interrupted(monkeypatch, 4, lambda: GraspMFSampler.train(across, config=SMALL, train_config=TRAIN))
    change = [[2, made_under, "native:another CPU"]]
    assert torch.load(state_path(out), weights_only=True)["identity"]["kernel_changes"] == change
    done = GraspMFSampler.train(options, config=SMALL, train_config=TRAIN)  # the same CPU again: no flag
    training = read_checkpoint(done).training
    assert training["kernel_changes"] == change and training["kernels"] == "native:another CPU"


def test_a_second_training_into_the_same_out_stops_before_training(tmp_path, capsys):
    from grasp_bench.bench import cli
    from grasp_bench.bench.runner.locks import exclusive_lock

    out = tmp_path / "graspmf.pt"
    with exclusive_lock(tmp_path / "graspmf.pt.lock", lambda holder: GraspBenchError(holder)):  # the first run
        code = cli.main(["train", "graspmf", "--train-set", "embedded", "--out", str(out), "--steps", "1",
                         "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and f"{out} is being trained by another process (pid" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["graspmf.pt.lock"]


def test_checkpoints_kept_along_the_way_are_the_run_at_those_steps(train_data, tmp_path, monkeypatch):
    """`keep_steps` writes steps/STEP/NAME.pt of the run itself; an interrupted and resumed run
    keeps the same ones, one lost in the interruption included."""
    keep = (2, 4, 6)
    straight = GraspMFSampler.train(TrainOptions(out=tmp_path / "a" / "graspmf.pt", data=train_data,
                                                 progress=False, keep_steps=keep), config=SMALL, train_config=TRAIN)
    kept = {s: kept_checkpoint_path(straight, s) for s in keep}
    assert kept[4] == tmp_path / "a" / "steps" / "4" / "graspmf.pt"
    assert [read_checkpoint(p).step for p in kept.values()] == list(keep)
    final, two, four = _weights(straight), _weights(kept[2]), _weights(kept[4])
    assert all(torch.equal(final[k], _weights(kept[6])[k]) for k in final)
    assert not all(torch.equal(two[k], four[k]) for k in two)

    out = tmp_path / "b" / "graspmf.pt"
    options = TrainOptions(out=out, data=train_data, progress=False, keep_steps=keep)
    _interrupted(monkeypatch, 4, lambda: GraspMFSampler.train(options, config=SMALL, train_config=TRAIN))
    kept_there = kept_checkpoint_path(out, 4)
    assert read_checkpoint(kept_there).step == 4
    kept_there.unlink()  # as if the run had stopped right after step 4, before keeping it
    GraspMFSampler.train(options, config=SMALL, train_config=TRAIN)
    for s in keep:
        a, b = _weights(kept[s]), _weights(kept_checkpoint_path(out, s))
        assert all(torch.equal(a[k], b[k]) for k in a), s


@pytest.mark.parametrize(("keep", "message"), [((4, 2), "must be increasing, got 4,2"),
                                               ((2, 7), r"must lie in 1\.\.6 \(the run's --steps\), got 2,7"),
                                               ((0, 3), r"must lie in 1\.\.6")])
def test_a_kept_step_list_that_is_not_increasing_or_beyond_the_run_is_refused_before_training(
        train_data, tmp_path, keep, message):  # fmt: skip
    options = TrainOptions(out=tmp_path / "graspmf.pt", data=train_data, progress=False, keep_steps=keep)
    with pytest.raises(GraspBenchError, match=message):
        GraspMFSampler.train(options, config=SMALL, train_config=TRAIN)
    assert not any(tmp_path.iterdir())
