"""A changed checkpoint or dataset file plans new jobs: a sweep never mixes results made from
other inputs with those it would make now."""

from __future__ import annotations

import shutil

import h5py
import torch

from grasp_bench.bench import cli
from grasp_bench.bench.runner.store import ResultsStore
from grasp_bench.methods.common.checkpoint import save_checkpoint
from grasp_bench.methods.graspmf.sampler import GraspMFSampler


def _checkpoint(path, shift: float = 0.0):
    """GraspMF at its test sizes; `shift` added to one weight makes other weights of one architecture."""
    small = GraspMFSampler.for_tests()
    with torch.no_grad():
        next(small.net.parameters()).add_(shift)
    save_checkpoint(path, method="graspmf", config=small.config, net=small.net, manifest_hash=None, step=1)


def _sweep(data, ckpts, run, capsys) -> str:
    argv = ["sweep", "--methods", "graspmf", "--checkpoints", str(ckpts), "--data", str(data), "--split", "ood",
            "--T", "1", "--grasps", "2", "--workers", "1", "--latency-repeats", "1", "--out", str(run),
            "--no-progress"]  # fmt: skip
    assert cli.main(argv) == 0
    return capsys.readouterr().out


def test_a_changed_checkpoint_or_data_file_plans_new_jobs(tiny_data, tmp_path, capsys):
    data, ckpts, run = tmp_path / "data", tmp_path / "ckpts", tmp_path / "run"
    shutil.copytree(tiny_data, data)
    ckpts.mkdir()
    _checkpoint(ckpts / "graspmf.pt")
    first = _sweep(data, ckpts, run, capsys)
    planned = int(first.split(" planned")[0].split()[-1])
    assert f"{planned} planned, 0 already done" in first
    assert f"{planned} planned, {planned} already done, 0 run now" in _sweep(data, ckpts, run, capsys)

    _checkpoint(ckpts / "graspmf.pt", shift=1e-3)  # other weights, same file name
    assert f"{planned} planned, 0 already done, {planned} run now" in _sweep(data, ckpts, run, capsys)
    with h5py.File(data / "grasps" / "Box_test_1.0.h5", "a") as f:  # the object's file changes
        f["object/mass"][()] = 0.06
    assert f"{planned} planned, 0 already done, {planned} run now" in _sweep(data, ckpts, run, capsys)
    with ResultsStore(run / "results.sqlite") as store:
        assert len(store.finished_keys()) == 3 * planned  # kept apart, never mixed
