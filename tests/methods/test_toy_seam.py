"""SO(3) seam toy: target construction, scoring, and the end-to-end pipeline (tiny budget)."""

import argparse
import csv
import math

import torch

from grasp_bench.bench.cli import toy_cmd
from grasp_bench.bench.core.lie import random_so3, so3_exp
from grasp_bench.methods.graspmf import toy_seam


def test_seam_targets_are_rotations_on_the_curve_with_tangent_y():
    u = torch.linspace(0, 2 * math.pi, 257, dtype=torch.float64)[:-1]
    R = toy_seam.seam_rotations(u)
    torch.testing.assert_close(R.transpose(-1, -2) @ R, torch.eye(3, dtype=R.dtype).expand_as(R))
    torch.testing.assert_close(torch.linalg.det(R), torch.ones(256, dtype=R.dtype))
    points, _ = toy_seam.seam_curve(u)
    torch.testing.assert_close(points.norm(dim=-1), torch.ones(256, dtype=R.dtype))
    du = 1e-6
    finite_diff = (toy_seam.seam_curve(u + du)[0] - toy_seam.seam_curve(u - du)[0]) / (2 * du)
    torch.testing.assert_close(R[..., 1], torch.nn.functional.normalize(finite_diff, dim=-1))
    assert toy_seam.seam_distance_deg(R).max() < 0.1
    assert toy_seam.seam_coverage(R) == 1.0


def test_a_sampler_collapsed_onto_half_the_seam_is_within_10deg_but_not_covering():
    """`within10deg` cannot see a collapse; `coverage` and `ks` do."""
    g = torch.Generator().manual_seed(0)
    spread = toy_seam.seam_rotations(2 * math.pi * torch.rand(2000, generator=g, dtype=torch.float64))
    half = toy_seam.seam_rotations(math.pi * torch.rand(2000, generator=g, dtype=torch.float64))
    for R in (spread, half):
        assert (toy_seam.seam_distance_deg(R) <= 10).all()
    assert toy_seam.seam_ks(spread) < 0.05 and toy_seam.seam_coverage(spread) == 1.0
    assert abs(toy_seam.seam_ks(half) - 0.5) < 0.05 and abs(toy_seam.seam_coverage(half) - 0.5) <= 0.02
    one_point = toy_seam.seam_rotations(torch.full((50,), 1.0, dtype=torch.float64))
    assert toy_seam.seam_ks(one_point) > 0.8


def test_seam_distance_of_rotations_off_the_seam():
    u = torch.rand(64, dtype=torch.float64) * 2 * math.pi
    R = toy_seam.seam_rotations(u)
    # A tilt about the tangent (y) axis moves the z-axis by that angle, normal to the curve.
    tilted = R @ so3_exp(torch.tensor([0.0, math.radians(4.0), 0.0], dtype=R.dtype).expand(64, 3))
    dist = toy_seam.seam_distance_deg(tilted)
    torch.testing.assert_close(dist, torch.full((64,), 4.0, dtype=R.dtype), atol=0.2, rtol=0)
    # Haar samples land within 10 degrees far less often than on-seam samples.
    haar = random_so3(4000, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    within = (toy_seam.seam_distance_deg(haar) <= 10).double().mean()
    assert 0.1 < within < 0.5


def test_pipeline_end_to_end_writes_csv_and_png(tmp_path):
    rows = toy_seam.run_seam_experiment(tmp_path, steps=3, seed=0, num_samples=50, budgets=(1, 2))
    with open(tmp_path / "seam.csv", newline="") as f:
        table = list(csv.reader(f))
    assert table[0] == ["model", "T", "within10deg", "mean_deg", "coverage", "ks"]
    expected = [("fm", 1), ("fm", 2), ("meanflow", 1), ("meanflow", 2)]
    assert [(r[0], int(r[1])) for r in table[1:]] == expected
    for row in table[1:]:
        assert 0.0 <= float(row[2]) <= 1.0 and 0.0 <= float(row[3]) <= 180.0
    assert [r.model for r in rows] == ["fm", "fm", "meanflow", "meanflow"]
    assert (tmp_path / "seam.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_runs_all_budgets(tmp_path, capsys):
    parser = argparse.ArgumentParser()
    toy_cmd.register(parser.add_subparsers(dest="command"))
    argv = ["toy", "seam", "--out", str(tmp_path), "--steps", "2", "--samples", "20"]
    args = parser.parse_args(argv)
    assert args.func(args) == 0
    with open(tmp_path / "seam.csv", newline="") as f:
        table = list(csv.DictReader(f))
    assert [int(r["T"]) for r in table] == list(toy_seam.STEP_BUDGETS) * 2
    assert "meanflow" in capsys.readouterr().out
