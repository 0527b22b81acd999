"""`grasp-bench bench endpoint`: one GraspMF jump from the training interpolant, by start time."""

import csv

import numpy as np
import pytest
import torch
from torch import nn

from grasp_bench.bench.cli import main
from grasp_bench.bench.core.interface import ObjectObservation
from grasp_bench.bench.core.lie import random_so3
from grasp_bench.methods.graspmf.endpoint_probe import jump_errors
from grasp_bench.methods.graspmf.sampler import GraspMFSampler


class _StandStill(nn.Module):
    """A GraspMF network whose endpoint is the pose it is given: X(H, s, t) = H."""

    def __init__(self, net: nn.Module) -> None:
        super().__init__()
        self.inner = net

    def encode(self, cloud):
        return self.inner.encode(cloud)

    def forward(self, z, F, R, p, s, t):
        return R, p


def _object(n_positives: int = 40) -> tuple[ObjectObservation, np.ndarray]:
    rng = np.random.default_rng(0)
    cloud = rng.normal(scale=0.03, size=(512, 3))
    poses = np.tile(np.eye(4), (n_positives, 1, 1))
    poses[:, :3, :3] = random_so3(n_positives, generator=torch.Generator().manual_seed(1), dtype=torch.float64).numpy()
    poses[:, :3, 3] = rng.normal(scale=0.05, size=(n_positives, 3))
    return ObjectObservation("blob", cloud), poses


def test_the_jump_of_a_network_that_stands_still_lands_where_it_starts():
    """Start and landing go through the same frame bookkeeping: equal when X(H) = H, and at t = 1
    the start is the positive itself."""
    sampler = GraspMFSampler.for_tests()
    sampler.net = _StandStill(sampler.net)
    observation, positives = _object()
    rows = jump_errors(sampler, observation, positives, times=(0.0, 0.5, 1.0), n=30)
    assert [r.t for r in rows] == [0.0, 0.5, 1.0]
    for r in rows:
        assert r.jump_rot_deg == pytest.approx(r.start_rot_deg, abs=1e-3)
        assert r.jump_centre_cm == pytest.approx(r.start_centre_cm, abs=1e-3)
        assert r.jump_within == r.start_within
    assert rows[-1].start_within == 1.0 and rows[-1].start_centre_cm < 1e-4
    assert rows[0].start_centre_cm > rows[1].start_centre_cm  # the prior lies farther from the data
    assert rows[0].start_within < 1.0


def test_an_untrained_network_moves_the_pose():
    sampler = GraspMFSampler.for_tests()
    observation, positives = _object()
    (row,) = jump_errors(sampler, observation, positives, times=(1.0,), n=30)
    assert row.start_centre_cm < 1e-4 and row.jump_centre_cm > 0.1


def test_bad_inputs_are_refused():
    sampler = GraspMFSampler.for_tests()
    observation, positives = _object()
    with pytest.raises(ValueError, match="no successful grasp"):
        jump_errors(sampler, observation, positives[:0], times=(0.5,))
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        jump_errors(sampler, observation, positives, times=(1.5,))


def test_the_command_probes_the_shipped_checkpoint_and_writes_its_rows(tmp_path, capsys):
    out = tmp_path / "endpoint.csv"
    code = main(["bench", "endpoint", "--objects", "1", "--grasps", "20", "--times", "0,0.9", "--out", str(out)])
    assert code == 0
    assert "jump" in capsys.readouterr().out
    with open(out) as f:
        rows = list(csv.DictReader(f))
    assert [float(r["t"]) for r in rows] == [0.0, 0.9]
    assert all(0.0 <= float(r["jump_within"]) <= 1.0 for r in rows)


@pytest.mark.parametrize("argv, message", [
    (["--times", "0,2"], "in [0, 1]"),
    (["--times", "a"], "comma-separated numbers"),
    (["--method", "egf"], "must be one of"),
    (["--split", "nope"], "no split"),
])
def test_the_command_names_a_bad_argument(argv, message, capsys):
    assert main(["bench", "endpoint", *argv]) == 2
    assert message in capsys.readouterr().err
