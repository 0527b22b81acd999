"""`bench.calibration.tolerance`: perturbations of the requested size, and the success rate falling with them."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy.spatial.transform import Rotation

from grasp_bench.bench.cli import main
from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.calibration.tolerance import CENTRE_DEPTH, PoseError, parse_levels, perturb_grasps


def _random_grasps(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, :3, :3] = Rotation.random(n, random_state=seed).as_matrix()
    poses[:, :3, 3] = rng.normal(scale=0.1, size=(n, 3))
    return poses


def _centres(poses: np.ndarray) -> np.ndarray:
    return poses[:, :3, 3] + CENTRE_DEPTH * poses[:, :3, 2]


@pytest.mark.parametrize("centre_m, rotation_deg", [(0.01, 5.0), (0.0, 30.0), (0.02, 0.0)])
def test_perturbation_has_the_requested_rms_errors(centre_m, rotation_deg):
    base = _random_grasps(20_000, seed=1)
    out = perturb_grasps(base, PoseError(centre_m, rotation_deg), np.random.default_rng(2))
    shift = np.linalg.norm(_centres(out) - _centres(base), axis=1)
    # The turn about the centre, measured independently with scipy in float64.
    angle = Rotation.from_matrix(out[:, :3, :3] @ np.transpose(base[:, :3, :3], (0, 2, 1))).magnitude()
    assert np.sqrt(np.mean(shift**2)) == pytest.approx(centre_m, rel=0.03, abs=1e-12)
    assert np.degrees(np.sqrt(np.mean(angle**2))) == pytest.approx(rotation_deg, rel=0.03, abs=1e-6)
    assert np.allclose(np.linalg.det(out[:, :3, :3]), 1.0)
    assert np.allclose(out[:, :3, :3] @ np.transpose(out[:, :3, :3], (0, 2, 1)), np.eye(3), atol=1e-12)
    assert np.array_equal(out[:, 3], base[:, 3])


def test_zero_error_leaves_grasps_unchanged_and_input_untouched():
    base = _random_grasps(50, seed=3)
    copy = base.copy()
    out = perturb_grasps(base, PoseError(0.0, 0.0), np.random.default_rng(0))
    assert np.allclose(out, base, atol=1e-15)
    assert np.array_equal(base, copy)


def test_levels_parse_and_reject_bad_input():
    assert parse_levels("0:0, 1:5") == [PoseError(0.0, 0.0), PoseError(0.01, 5.0)]
    for bad in ("", "1", "a:b", "1:2:3", "-1:0", "nan:0"):
        with pytest.raises(GraspBenchError):
            parse_levels(bad)


def test_success_rate_falls_with_pose_error(tiny_data, tmp_path, capsys):
    """The box's eight positives all hold unperturbed; moved 8 cm (RMS) or turned 40 degrees
    (RMS) about their centres, most collide or close on nothing."""
    out = tmp_path / "tolerance.csv"
    assert main(["bench", "tolerance", "--data", str(tiny_data), "--split", "ood", "--grasps", "8",
                 "--levels", "0:0,8:0,0:40", "--workers", "1", "--no-progress", "--out", str(out)]) == 0
    assert "8 positives per level" in capsys.readouterr().out
    table = pd.read_csv(out)
    assert list(table.centre_cm) == [0.0, 8.0, 0.0] and list(table.trials) == [8, 8, 8]
    assert table.SR[0] == 1.0
    assert table.SR[1] <= 0.5 and table.SR[2] <= 0.5
    assert np.allclose(table.drop(columns=["centre_cm", "rotation_deg", "trials", "SR", "SR_objects"]).sum(axis=1), 1.0)


def test_unknown_split_is_a_one_line_error(tiny_data, capsys):
    assert main(["bench", "tolerance", "--data", str(tiny_data), "--split", "nope"]) != 0
    assert "no split 'nope'" in capsys.readouterr().err
