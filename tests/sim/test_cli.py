"""`grasp-bench evaluate` and `grasp-bench bench sim` end to end (small sizes)."""

import csv

import numpy as np
import pytest
import trimesh

from grasp_bench.bench.cli import main
from grasp_bench.sim import SimConfig
from grasp_bench.sim.engine import full_trial_steps

from .conftest import DATA, MUG_H5, centred_grasp


def test_evaluate_h5_prints_agreement_last_and_writes_csv(tmp_path, capsys):
    out = tmp_path / "verdicts.csv"
    code = main(["evaluate", "--h5", str(MUG_H5), "--mesh-root", str(DATA), "--limit", "3",
                 "--workers", "1", "--out", str(out)])
    assert code == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[-1].startswith("agreement: accuracy=") and " balanced=" in lines[-1]
    assert any(line.startswith("success rate:") for line in lines)
    with open(out) as f:
        rows = list(csv.DictReader(f))
    assert [r["index"] for r in rows] == ["0", "1", "2"]
    assert set(rows[0]) == {"index", "success", "reason", "label"}


@pytest.mark.parametrize("collision", ["mesh", "decimated", "vhacd"])
def test_evaluate_mesh_and_npy(tmp_path, capsys, monkeypatch, collision):
    monkeypatch.setenv("GRASP_BENCH_CACHE", str(tmp_path / "cache"))
    mesh_path, grasps_path = tmp_path / "box.obj", tmp_path / "grasps.npy"
    trimesh.creation.box((0.04, 0.04, 0.04)).export(mesh_path)
    np.save(grasps_path, np.stack([centred_grasp(), centred_grasp((0.15, 0.0, 0.0))]))
    out = tmp_path / "v.csv"
    assert main(["evaluate", "--mesh", str(mesh_path), "--poses", str(grasps_path),
                 "--workers", "1", "--out", str(out), "--object-collision", collision]) == 0
    printed = capsys.readouterr().out
    assert "success rate: 0.500 (1/2)" in printed
    expected = SimConfig().replace(object_collision=collision).fingerprint()[:12]
    assert f"config: {expected}" in printed
    assert (tmp_path / "cache" / "vhacd").is_dir() == (collision == "vhacd")
    with open(out) as f:
        rows = list(csv.DictReader(f))
    assert [r["reason"] for r in rows] == ["success", "nothing_between_fingers"]


def test_evaluate_sim_options_set_config_fields(capsys):
    code = main(["evaluate", "--h5", str(MUG_H5), "--mesh-root", str(DATA), "--limit", "2",
                 "--workers", "1", "--sim", "early_exit=true", "--sim", "finger_collision=pad",
                 "--sim", "rotation_shake_lever_ref=0.05"])
    assert code == 0
    expected = SimConfig(early_exit=True, finger_collision="pad", rotation_shake_lever_ref=0.05)
    assert f"config: {expected.fingerprint()[:12]}" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["evaluate"], "give --h5"),
        (["evaluate", "--h5", "missing.h5", "--mesh-root", "."], "missing.h5"),
        (["evaluate", "--mesh", "missing.obj", "--poses", "missing.npy"], "missing.npy"),
        (["evaluate", "--h5", "x.h5", "--object-collision", "vhacd", "--vhacd-resolution", "5"],
         "vhacd_resolution"),
        (["evaluate", "--h5", "x.h5", "--sim", "no_such_field=1"], "no_such_field"),
        (["evaluate", "--h5", "x.h5", "--sim", "finger_collision=hull"], "finger_collision"),
    ],
)
def test_evaluate_user_errors_are_one_line(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_bench_sim_small(capsys, tmp_path, monkeypatch):
    monkeypatch.setenv("GRASP_BENCH_CACHE", str(tmp_path))
    assert main(["bench", "sim", "--grasps", "2", "--workers", "1"]) == 0
    out = capsys.readouterr().out
    assert "cylinder" in out and "check/no" in out and "us/step" in out and "vhacd/dflt" in out
    assert "decimated" in out
    assert f"takes {full_trial_steps(SimConfig())} physics steps" in out


@pytest.mark.slow
def test_bench_sim_all_workers(capsys, tmp_path, monkeypatch):
    monkeypatch.setenv("GRASP_BENCH_CACHE", str(tmp_path))
    assert main(["bench", "sim", "--grasps", "20"]) == 0
    assert "all/1" in capsys.readouterr().out
