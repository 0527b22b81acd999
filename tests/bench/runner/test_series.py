"""A training run's kept checkpoints swept as rows NAME@STEP (`sweep --series`), and the report's
curve of success rate against training compute drawn from them."""

import numpy as np
import pandas as pd
import pytest
import torch

from grasp_bench.bench import cli
from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.core.interface import TrainOptions
from grasp_bench.bench.runner import plan
from grasp_bench.bench.runner.plan import SweepConfig, planned_jobs
from grasp_bench.bench.runner.series import (
    kept_step_folders,
    recipe_digest,
    series_record,
    series_row,
)
from grasp_bench.bench.runner.store import ResultsStore
from grasp_bench.bench.runner.sweep import run_sweep
from grasp_bench.methods.common.checkpoint import read_checkpoint, save_torch_file
from grasp_bench.methods.graspmf.sampler import GraspMFSampler
from grasp_bench.reports.compute_curve import compute_plot, fastest_table, trend_table
from grasp_bench.reports.report import write_report
from grasp_bench.reports.summary import store_method_info
from grasp_bench.methods.common import VNEncoderConfig
from grasp_bench.methods.common.trainer import TrainConfig
from grasp_bench.methods.graspmf.config import GraspMFConfig

KEEP = (1, 2, 3)
# A GraspMF network small enough to train three steps in a second.
TINY = GraspMFConfig().with_changes(num_points=64, embed_dim=8, fourier_dim=4, trunk_dims=(16,), feature_dim=4,
                                    head_dims=(16,), encoder=VNEncoderConfig(hidden_channels=4, out_channels=4, k=4,
                                                                             num_blocks=1))
THREE_STEPS = TrainConfig(steps=3, objects_per_batch=1, grasps_per_object=4, cloud_points=64, sdf_points=32,
                          threads=1)


@pytest.fixture(scope="module")
def series_run(train_data, tmp_path_factory):
    """A three-step GraspMF run (tiny network) that kept its checkpoint at every step."""
    out = tmp_path_factory.mktemp("series") / "graspmf.pt"
    GraspMFSampler.train(TrainOptions(out=out, data=train_data, progress=False, keep_steps=KEEP), config=TINY,
                         train_config=THREE_STEPS)
    return out.parent


def _config(tiny_data, out, **kw):
    base = dict(out=out, methods=("graspmf",), budgets=(1,), splits=("ood",), grasps=4, workers=1, data=tiny_data,
                latency_warmup=1, latency_repeats=1, orientation="canonical")
    return SweepConfig(**{**base, **kw})


def test_a_row_name_carries_the_method_and_the_step():
    assert series_row("graspmf", 2500) == "graspmf@2500"


def test_kept_steps_come_in_numeric_order_and_a_folder_without_them_is_refused(tmp_path):
    for step in (10000, 2500, 40000):
        (tmp_path / "steps" / str(step)).mkdir(parents=True)
    (tmp_path / "steps" / "notes").mkdir()
    assert [s for s, _ in kept_step_folders(tmp_path)] == [2500, 10000, 40000]
    with pytest.raises(GraspBenchError, match="no kept checkpoints there"):
        kept_step_folders(tmp_path / "elsewhere")


def test_the_recipe_is_the_training_not_the_machine_it_ran_on():
    training = {"method": "graspmf", "config": {"a": 1}, "seed": 0, "manifest": "m", "kernels": "native:x",
                "processes": 1, "train": {"steps": 40000, "lr": 1e-3, "threads": 1, "save_every": 100}}
    same = {**training, "kernels": "pinned-1", "processes": 2, "kernel_changes": [[5, "native:x", "pinned-1"]],
            "train": {**training["train"], "threads": 2, "save_every": 10}}
    assert recipe_digest(training) == recipe_digest(same)
    for change in ({"seed": 1}, {"train": {**training["train"], "steps": 10000}},
                   {"train": {**training["train"], "lr": 1e-4}}, {"manifest": "other"}):
        assert recipe_digest({**training, **change}) != recipe_digest(training), change
    assert recipe_digest(None) is None


def test_a_kept_checkpoint_records_its_run_and_a_misplaced_one_is_refused(series_run, tmp_path):
    ckpt = series_run / "steps" / "2" / "graspmf.pt"
    training = read_checkpoint(ckpt).training
    assert training["train"]["steps"] == 3 and training["processes"] == 1 and training["kernels"]
    record = series_record(GraspMFSampler, "graspmf", 2, ckpt)
    assert record["step"] == 2 and record["total_steps"] == 3 and record["recipe"] == recipe_digest(training)
    assert record["train_seconds"] > 0
    wide = {**training, "processes": 3, "train": {**training["train"], "threads": 2}}
    for recorded, cores in ((wide, 6), (None, None)):  # threads x processes; nothing made up when unrecorded
        fake = type("Fake", (), {"checkpoint_record": classmethod(
            lambda cls, path, t=recorded: {"step": 2, "train_seconds": 10.0, "training": t})})
        assert series_record(fake, "fake", 2, ckpt)["core_seconds"] == (None if cores is None else 10.0 * cores)
    with pytest.raises(GraspBenchError, match="a checkpoint of step 2 in the folder of step 3"):
        series_record(GraspMFSampler, "graspmf", 3, ckpt)
    silent = type("Silent", (), {"checkpoint_record": classmethod(lambda cls, path: None)})
    with pytest.raises(GraspBenchError, match="silent's checkpoints do not record their training step"):
        series_record(silent, "silent", 2, ckpt)


def test_a_checkpoint_of_format_1_still_loads_without_a_training_record(series_run, tmp_path):
    data = torch.load(series_run / "graspmf.pt", weights_only=True)
    del data["training"]
    save_torch_file(tmp_path / "old.pt", {**data, "format": "grasp-bench-checkpoint/1"})
    assert read_checkpoint(tmp_path / "old.pt").training is None


def test_a_series_sweeps_every_kept_step_as_its_own_row_beside_the_shipped_one(series_run, tiny_data, tmp_path):
    out = tmp_path / "run"
    result = run_sweep(_config(tiny_data, out, series=series_run), progress=False)
    assert (result.planned, result.failed) == (6, [])  # 3 steps x T in {1, 5 (native)}
    # The last kept checkpoint swept as the method itself: its own row and keys, in the same store.
    plain = _config(tiny_data, out, checkpoints=series_run / "steps" / "3")
    assert not {j.key for j in planned_jobs(plain)} & {j.key for j in planned_jobs(_config(tiny_data, out,
                                                                                           series=series_run))}
    run_sweep(plain, progress=False)
    with ResultsStore(out / "results.sqlite") as store:
        rows = set(store.frame("jobs").method)
        info = store_method_info(store.frame("runs"))
    assert rows == {"graspmf", "graspmf@1", "graspmf@2", "graspmf@3"}
    assert info["graspmf@2"]["series_of"] == "graspmf" and info["graspmf@2"]["step"] == 2
    assert info["graspmf@2"]["native_T"] == 5 and "series_of" not in info["graspmf"]

    report = write_report(out, recording=False)
    main = pd.read_csv(report.folder / "main_table.csv")
    assert set(main.method) == {"graspmf"}  # the series rows stay off the main table
    curve = pd.read_csv(report.folder / "compute_curve.csv")
    assert sorted(zip(curve["T"], curve.step)) == [(1, 1), (1, 2), (1, 3), (5, 1), (5, 2), (5, 3)]
    assert (curve.core_hours.diff().dropna()[curve.step.iloc[1:] > 1] >= 0).all()
    assert curve.recipe.nunique() == 1 and (curve.sr_low <= curve.sr).all() and (curve.sr <= curve.sr_high).all()
    trend = pd.read_csv(report.folder / "compute_trend.csv")  # a line per T with three steps past its last 0 %
    learning = [T for T, g in curve.groupby("T") if (g.sort_values("step").sr.to_numpy() > 0)[-3:].all()]
    assert sorted(trend["T"]) == learning and "gain_per_doubling" in trend
    assert (report.folder / "compute_curve.png").stat().st_size > 0
    assert "## Success rate against training compute" in (report.folder / "report.md").read_text()


def test_a_store_with_two_recipes_for_one_method_draws_no_curve_through_them(series_run, train_data, tiny_data,
                                                                           tmp_path):
    """The second run replaces the first's T = 5 jobs of step 1, not its T = 1 ones: the recipe is
    each job's own run's, not the latest run's record of the row."""
    other = tmp_path / "seed1" / "graspmf.pt"
    GraspMFSampler.train(TrainOptions(out=other, data=train_data, seed=1, progress=False, keep_steps=(1,)),
                         config=TINY, train_config=THREE_STEPS)
    out = tmp_path / "run"
    run_sweep(_config(tiny_data, out, series=series_run), progress=False)  # T = 1 and the native 5
    run_sweep(_config(tiny_data, out, budgets=(2,), series=other.parent), progress=False)  # T = 2 and 5, step 1
    with pytest.raises(GraspBenchError, match=r"holds 2 training recipes for graspmf \(.*\): a curve runs through"):
        write_report(out, recording=False)


def test_a_series_without_methods_has_the_kept_ones_and_names_what_a_step_lacks(series_run, tiny_data, tmp_path):
    jobs = planned_jobs(_config(tiny_data, tmp_path, methods=None, series=series_run))
    assert {j.method for j in jobs} == {"graspmf@1", "graspmf@2", "graspmf@3"}  # no other registered method
    skipped = []
    plan._plan(_config(tiny_data, tmp_path, methods=("graspmf", "se3dif"), series=series_run), skipped)
    assert skipped == ["se3dif@1", "se3dif@2", "se3dif@3"]


def test_series_input_errors_are_one_line(tmp_path, capsys, series_run, tiny_data):
    with pytest.raises(GraspBenchError, match="leave out --checkpoints"):
        SweepConfig(series=series_run, checkpoints=tmp_path)
    for bad in ({"filters": ("none", "cloud")}, {"observation": "partial"}):
        with pytest.raises(GraspBenchError, match="leave out --filter and --observation partial"):
            SweepConfig(series=series_run, **bad)
    with pytest.raises(GraspBenchError, match="oracle needs no checkpoint, so no training run has a series"):
        planned_jobs(_config(tiny_data, tmp_path, methods=("graspmf", "oracle"), series=series_run))
    code = cli.main(["sweep", "--series", str(tmp_path / "nowhere"), "--out", str(tmp_path / "r"), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "no kept checkpoints there" in err


def test_the_trend_is_a_line_in_log_steps_carried_to_the_target_with_its_interval():
    steps = np.array([2500, 5000, 10000, 20000, 40000])
    noise = np.array([0.3, -0.2, 0.0, 0.2, -0.3])
    curve = pd.DataFrame({"method": "m", "T": 5, "split": "id", "step": steps,
                          "sr": 10 + 6 * np.log2(steps / 2500) + noise})
    row = trend_table(curve, target_steps=2500 * 2**6).iloc[0]
    assert row.gain_per_doubling == pytest.approx(6, abs=0.2) and row.points == 5
    assert row.extrapolated == pytest.approx(46, abs=1.5)  # 10 + 6 x 6 doublings
    assert row.extrapolated_low < row.extrapolated < row.extrapolated_high
    assert not row.clipped
    far = trend_table(curve, target_steps=2500 * 2**20).iloc[0]
    assert far.clipped and far.extrapolated == 100  # the line left [0, 100]: clipped, and said so
    assert trend_table(curve.head(2)).empty  # two points make no trend with an interval
    staged = curve.assign(sr=[0.0, 0.0, 30.0, 36.0, 42.0])  # learning begins after a first stage
    row = trend_table(staged).iloc[0]
    assert (row.first_step, row.points) == (10000, 3) and row.gain_per_doubling == pytest.approx(6)
    assert trend_table(curve.assign(sr=[0.0, 0.0, 0.0, 39.0, 50.0])).empty  # two points after the last zero


def test_the_fastest_method_is_the_one_with_the_higher_success_at_equal_compute():
    curve = pd.DataFrame({"method": ["a"] * 3 + ["b"] * 3, "T": 1, "split": "id",
                          "core_hours": [0.1, 1.0, 10.0, 0.5, 5.0, 50.0], "sr": [10, 20, 30, 10, 40, 50]})
    table = fastest_table(curve)
    assert np.allclose(sorted(set(table.core_hours)), [0.5, np.sqrt(5), 10.0])
    at_ten = table[np.isclose(table.core_hours, 10.0)].set_index("method")
    assert at_ten.loc["a", "sr"] == pytest.approx(30) and at_ten.loc["b", "rank"] == 1


def test_lines_without_core_hours_are_drawn_against_steps_and_left_out_of_equal_compute(tmp_path):
    curve = pd.DataFrame({"method": ["a"] * 3 + ["b"] * 3, "T": 1, "split": "id", "step": [1, 2, 4] * 2,
                          "core_hours": [0.1, 0.2, 0.4, np.nan, np.nan, np.nan], "sr": [10, 20, 30, 5, 6, 7],
                          "sr_low": 0, "sr_high": 40})
    assert set(fastest_table(curve).method) == {"a"}
    assert compute_plot(curve, tmp_path / "curve.png").stat().st_size > 0
