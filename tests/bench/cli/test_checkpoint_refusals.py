"""Checkpoints that cannot be used are refused by name, in one line that says what was expected:
through `grasp-bench predict --checkpoint FILE` and a sweep's `--checkpoints DIR` alike.

The checkpoints are GraspMF's at its small test sizes (`GraspMFSampler.test_config`), so each
case loads in milliseconds."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
import trimesh

from grasp_bench.bench import cli
from grasp_bench.bench.runner.store import ResultsStore
from grasp_bench.methods.common.checkpoint import CHECKPOINT_FORMAT, save_checkpoint, weights_mismatch
from grasp_bench.methods.graspmf.sampler import GraspMFSampler


def _good(path: Path, config=None) -> Path:
    """A GraspMF checkpoint of the test sizes (its weights); `config` replaces the config stored."""
    small = GraspMFSampler.for_tests()
    return save_checkpoint(path, method="graspmf", config=config or small.config, net=small.net,
                           manifest_hash=None, step=1)  # fmt: skip


def _bad(kind: str, path: Path) -> tuple[Path, str]:
    """A checkpoint of `kind` at `path`, and the text its refusal must hold."""
    good = _good(path).read_bytes()
    if kind == "truncated":
        path.write_bytes(good[: len(good) // 2])
        return path, "cannot be read: corrupt, truncated or not a torch file"
    if kind == "zero-bytes":
        path.write_bytes(b"")
        return path, "cannot be read: corrupt, truncated or not a torch file"
    data = torch.load(path, weights_only=True)
    if kind == "other-method":
        data["method"] = "se3dif"
        message = "holds a 'se3dif' model, not 'graspmf'"
    elif kind == "other-architecture":  # sizes in its config that its weights do not have
        wide = GraspMFSampler.test_config().with_changes(head_dims=(96,))
        data["config"] = wide.to_dict()
        message = "does not fit graspmf's network built from its config: tensor "
    elif kind == "future-format":
        data["format"] = "grasp-bench-checkpoint/3"
        message = f"has format 'grasp-bench-checkpoint/3', newer than the {CHECKPOINT_FORMAT!r} this grasp-bench reads"
    else:
        raise AssertionError(kind)
    torch.save(data, path)
    return path, message


KINDS = ["truncated", "zero-bytes", "other-method", "other-architecture", "future-format"]


@pytest.fixture(scope="module")
def cloud(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("cloud") / "box.npy"
    np.save(path, trimesh.creation.box((0.06, 0.04, 0.10)).sample(256, seed=0).astype(np.float32))
    return path


def test_a_good_test_size_checkpoint_predicts(tmp_path, cloud, capsys):
    """The cases below fail for the defect each plants, not for the test sizes."""
    ckpt = _good(tmp_path / "graspmf.pt")
    assert cli.main(["predict", "--method", "graspmf", "--cloud", str(cloud), "--checkpoint", str(ckpt),
                     "--out", str(tmp_path / "g.npy"), "--T", "1"]) == 0  # fmt: skip
    assert np.load(tmp_path / "g.npy").shape[1:] == (4, 4)


@pytest.mark.parametrize("kind", KINDS)
def test_predict_refuses_an_unusable_checkpoint_by_name(kind, tmp_path, cloud, capsys):
    ckpt, message = _bad(kind, tmp_path / "graspmf.pt")
    out = tmp_path / "g.npy"
    assert cli.main(["predict", "--method", "graspmf", "--cloud", str(cloud), "--checkpoint", str(ckpt),
                     "--out", str(out), "--T", "1"]) == 2  # fmt: skip
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(ckpt) in err and message in err, err
    assert not out.exists() and not list(tmp_path.glob("*.tmp"))


def test_weights_mismatch_names_the_first_tensor_that_differs():
    a = {"x": torch.zeros(2, 3), "y": torch.zeros(4)}
    assert weights_mismatch(a, {"x": torch.zeros(2, 3), "y": torch.zeros(4)}) is None
    assert weights_mismatch(a, {"x": torch.zeros(1, 3), "y": torch.zeros(4)}) == (
        "tensor 'x' has shape (1, 3) in the file, (2, 3) in the network; 1 of 2 tensors differ in shape")
    assert weights_mismatch(a, {"x": torch.zeros(2, 3)}) == "the file lacks 'y' (1 tensors missing, 0 unexpected)"


@pytest.mark.parametrize("kind", ["truncated", "other-architecture", "future-format"])
def test_a_sweep_records_each_job_of_an_unusable_checkpoint_as_failed_with_the_reason(kind, tmp_path, tiny_data,
                                                                                      capsys):  # fmt: skip
    (tmp_path / "ckpts").mkdir()
    ckpt, message = _bad(kind, tmp_path / "ckpts" / "graspmf.pt")
    run = tmp_path / "run"
    argv = ["sweep", "--methods", "graspmf", "--checkpoints", str(ckpt.parent), "--data", str(tiny_data),
            "--split", "ood", "--T", "1", "--grasps", "2", "--workers", "1", "--latency-repeats", "1",
            "--out", str(run), "--no-progress"]  # fmt: skip
    assert cli.main(argv) == 1
    out = capsys.readouterr().out
    assert "job(s) failed" in out and message in out
    with ResultsStore(run / "results.sqlite") as store:
        jobs = store.frame("jobs")
    assert set(jobs.status) == {"failed"} and all(message in e for e in jobs.message)
