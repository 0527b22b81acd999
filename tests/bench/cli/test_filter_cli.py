"""`--filter` and `--oversample` on `sweep` and `predict`, and `bench filter`: one-line errors
before any work, filtered grasps written, the false-rejection table printed."""

import numpy as np
import pandas as pd
import pytest
import trimesh

from grasp_bench.bench import cli
from grasp_bench.sim.cloud_filter import CloudFilter

_BAD = [
    (["--oversample", "0", "--filter", "cloud"], "--oversample must be an integer >= 1, got 0"),
    (["--oversample", "1.5"], "--oversample must be an integer >= 1, got '1.5'"),
    (["--oversample", "300", "--grasps", "4", "--filter", "cloud"], "--oversample 300 x --grasps 4 = 1200 grasps"),
    (["--filter", "none,clod"], "unknown filter 'clod'. Did you mean 'cloud'? Known filters: none, collision"),
    (["--filter", "cloud", "--filter-min-points", "0"], "filter min_points must be an integer >= 1, got 0"),
]


@pytest.mark.parametrize("argv, message", _BAD)
def test_bad_filter_arguments_of_a_sweep_fail_in_one_line_before_any_job(argv, message, tmp_path, tiny_data,
                                                                          capsys):
    out = tmp_path / "run"
    code = cli.main(["sweep", "--methods", "oracle", "--data", str(tiny_data), "--out", str(out), "--no-progress",
                     *argv])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith(f"grasp-bench: error: {message}") and err.count("\n") == 1
    assert not out.exists()


def _cloud(tmp_path):
    box = trimesh.creation.box(extents=(0.04, 0.06, 0.10))
    cloud = np.asarray(trimesh.sample.sample_surface(box, 600, seed=0)[0], np.float32)
    np.save(tmp_path / "c.npy", cloud)
    return cloud


@pytest.mark.parametrize("argv, message", [
    (["--oversample", "0"], "--oversample must be an integer >= 1, got 0"),
    (["--oversample", "many", "--filter", "cloud"], "--oversample must be an integer >= 1, got 'many'"),
    (["--oversample", "11", "--grasps", "1000", "--filter", "cloud"], "--oversample 11 x --grasps 1000 = 11000"),
    (["--filter", "colision"], "unknown filter 'colision'. Did you mean 'collision'?"),
])
def test_bad_filter_arguments_of_predict_fail_in_one_line_before_sampling(argv, message, tmp_path, capsys):
    _cloud(tmp_path)
    out = tmp_path / "g.npy"
    code = cli.main(["predict", "--method", "prior", "--cloud", str(tmp_path / "c.npy"), "--out", str(out), *argv])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith(f"grasp-bench: error: {message}") and err.count("\n") == 1
    assert not out.exists()


def test_predict_through_the_filter_writes_the_first_survivors_only(tmp_path, capsys):
    cloud = _cloud(tmp_path)
    out = tmp_path / "g.npy"
    assert cli.main(["predict", "--method", "antipodal", "--cloud", str(tmp_path / "c.npy"), "--grasps", "10",
                     "--filter", "cloud", "--oversample", "3", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    poses = np.load(out)
    assert poses.shape == (10, 4, 4) and "cloud filter:" in printed and "of 30 drawn passed" in printed
    assert CloudFilter().keep(poses, cloud).all()


def test_bench_filter_prints_the_false_rejections_and_the_cost(tiny_data, tmp_path, capsys):
    csv = tmp_path / "curve.csv"
    assert cli.main(["bench", "filter", "--data", str(tiny_data), "--split", "id,ood", "--margins", "0,3",
                     "--out", str(csv)]) == 0
    printed = capsys.readouterr().out
    assert "false rejections of the stored positives of 2 objects" in printed and "ms per 400 grasps" in printed
    curve = pd.read_csv(csv)
    full = curve[curve.observation == "full"].set_index("margin_mm")
    assert list(full.index) == [0, 3] and (full.positives > 0).all()
    assert full.loc[3, "collision_pct"] >= full.loc[0, "collision_pct"]  # a bigger hand drops no fewer
    assert (full.cloud_pct >= full.collision_pct).all()
