"""Sweep arguments checked before any work; latencies never lost."""

import sqlite3

import pytest

from grasp_bench.bench import cli
from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.runner.store import ResultsStore
from grasp_bench.bench.runner.plan import SweepConfig
from grasp_bench.bench.runner.sweep import run_sweep


@pytest.mark.parametrize("argv, message", [
    (["--latency-repeats", "0"], "--latency-repeats must be an integer >= 1, got 0"),
    (["--latency-repeats", "-3"], "--latency-repeats must be an integer >= 1"),
    (["--workers", "0"], "--workers must be an integer >= 1, got 0"),
    (["--workers", "-2"], "--workers must be an integer >= 1"),
    (["--seeds", "0,-1"], "--seeds must be an integer >= 0, got -1"),
])
def test_bad_sweep_arguments_fail_before_the_run_is_recorded(argv, message, tmp_path, tiny_data, capsys):
    out = tmp_path / "run"
    code = cli.main(["sweep", "--methods", "oracle", "--data", str(tiny_data), "--out", str(out),
                     "--no-progress", *argv])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith(f"grasp-bench: error: {message}") and err.count("\n") == 1
    assert not out.exists()


def test_repeated_entries_run_once():
    config = SweepConfig(methods=("oracle", "prior", "oracle"), budgets=(5, 1, 5), splits=("id", "id"),
                         seeds=(1, 0, 1))
    assert (config.methods, config.budgets, config.splits, config.seeds) == (
        ("oracle", "prior"), (5, 1), ("id",), (1, 0))
    with pytest.raises(GraspBenchError, match="at least one"):
        SweepConfig(seeds=())


def test_a_failed_timing_is_reported_and_the_next_run_times_the_job(tiny_data, tmp_path, plugin_factory):
    """The sampler fails on its first call only (the warm-up): the job is stored without a
    latency, the sweep says so, and the next run measures it without simulating again."""
    root = plugin_factory(tmp_path / "plug", "gb_flaky", "gb_flaky_method", "flaky")
    module = root / "gb_flaky_method.py"
    module.write_text(module.read_text().replace(
        "    def _sample(self, centroid, n, T, seed):\n",
        "    calls = 0\n\n    def _sample(self, centroid, n, T, seed):\n"
        "        type(self).calls += 1\n"
        "        if type(self).calls == 1:\n            raise RuntimeError('timer hiccup')\n"))
    config = SweepConfig(out=tmp_path / "run", methods=("flaky",), budgets=(4,), splits=("ood",),
                         grasps=4, workers=1, data=tiny_data, latency_warmup=1, latency_repeats=1)
    first = run_sweep(config, progress=False)
    assert first.done == 1 and first.untimed == {("flaky", 4): "RuntimeError: timer hiccup"}
    with ResultsStore(config.out / "results.sqlite") as store:
        assert store.frame("samples").latency_ms.isna().all()
    again = run_sweep(config, progress=False)
    assert (again.skipped, again.done, again.untimed) == (1, 0, {})
    with ResultsStore(config.out / "results.sqlite") as store:
        samples = store.frame("samples")
        assert samples.latency_ms.notna().all() and len(store.frame("trials")) == 4


def test_a_job_stored_without_latency_is_timed_by_the_next_run(tiny_data, tmp_path):
    config = SweepConfig(out=tmp_path / "run", methods=("oracle",), splits=("ood",), grasps=4,
                         workers=1, data=tiny_data, latency_warmup=1, latency_repeats=1)
    run_sweep(config, progress=False)
    with sqlite3.connect(config.out / "results.sqlite") as db:  # as a run with 0 repeats left it
        db.execute("UPDATE samples SET latency_ms = NULL, latency_iqr_ms = NULL")
    db.close()
    again = run_sweep(config, progress=False)
    assert (again.skipped, again.done) == (1, 0)
    with ResultsStore(config.out / "results.sqlite") as store:
        assert store.frame("samples").latency_ms.notna().all()


def test_more_grasps_per_job_than_fit_are_refused_when_parsing(tmp_path, capsys, monkeypatch):
    def never(*args, **kwargs):  # what took the memory: a sweep of 10 million grasps per job
        raise AssertionError("the sweep started")

    monkeypatch.setattr("grasp_bench.bench.runner.sweep.run_sweep", never)
    with pytest.raises(SystemExit) as info:
        cli.main(["sweep", "--grasps", "10000000", "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err
    assert info.value.code == 2 and "argument --grasps: at most 1000" in err and not (tmp_path / "run").exists()
    with pytest.raises(GraspBenchError, match="--grasps must be at most 1000"):
        SweepConfig(grasps=1001)


def test_a_missing_checkpoint_folder_is_named_with_the_methods_it_left_out(tmp_path, tiny_data, capsys):
    code = cli.main(["sweep", "--checkpoints", str(tmp_path / "typo"), "--split", "ood", "--grasps", "2",
                     "--T", "1", "--workers", "1", "--data", str(tiny_data), "--out", str(tmp_path / "run"),
                     "--no-progress", "--latency-repeats", "1"])
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.startswith("not run"))
    assert code == 0 and "graspmf" in line and "se3dif" in line
    assert f"the checkpoint folder {tmp_path / 'typo'} does not exist; check --checkpoints" in line


def test_a_mesh_beyond_the_limit_fails_its_jobs_without_naming_an_option_the_sweep_lacks(
        tmp_path, tiny_data, monkeypatch):
    monkeypatch.setattr("grasp_bench.sim.inputs.PYBULLET_MAX_VERTICES", 4)  # the box has 8 vertices
    config = SweepConfig(out=tmp_path / "run", methods=("prior",), budgets=(1,), splits=("ood",), grasps=2,
                         workers=1, data=tiny_data, latency_warmup=0, latency_repeats=1)
    result = run_sweep(config, progress=False)
    (job, message), = result.failed
    assert "exceed pybullet's limit" in message and "simplify the mesh" in message
    assert "--object-collision" not in message


def test_an_emd_that_cannot_be_computed_is_stored_missing(tmp_path, tiny_data, monkeypatch):
    from grasp_bench.bench.runner import metrics

    monkeypatch.setattr(metrics, "emd", lambda *a, **k: float("nan"))
    config = SweepConfig(out=tmp_path / "run", methods=("oracle",), budgets=(1,), splits=("ood",), grasps=2,
                         workers=1, data=tiny_data, latency_warmup=0, latency_repeats=1)
    run_sweep(config, progress=False)
    with sqlite3.connect(tmp_path / "run" / "results.sqlite") as db:
        assert db.execute("SELECT emd, emd_floor FROM samples").fetchall() == [(None, None)]
