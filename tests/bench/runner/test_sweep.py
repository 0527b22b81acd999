"""The sweep runner end to end on a two-object dataset (the real ACRONYM Mug and a box)."""

import json
import shutil
import tempfile
from pathlib import Path

import pandas as pd
import pytest

from grasp_bench.bench.runner.store import ResultsStore
from grasp_bench.bench.runner.plan import SweepConfig
from grasp_bench.bench.runner.sweep import run_sweep
from grasp_bench.reports.summary import per_budget, per_object, load_frames



def _config(tiny_data, out, **kw):
    base = dict(out=out, methods=("oracle", "prior"), budgets=(1, 2), grasps=6, workers=2,
                data=tiny_data, latency_warmup=1, latency_repeats=1)
    base.update(kw)
    return SweepConfig(**base)


def _tables(out: Path) -> pd.DataFrame:
    frames = load_frames(out / "results.sqlite")
    table = per_budget(per_object(frames["trials"], frames["samples"]))
    return table[["method", "T", "split", "objects", "sr_mean", "emd_mean"]].sort_values(["method", "T", "split"])


def test_sweep_stores_every_trial_and_resumes(tiny_data, tmp_path):
    out = tmp_path / "run"
    first = run_sweep(_config(tiny_data, out), progress=False)
    # oracle and prior ignore T: once each (native T = 1) per object
    assert (first.planned, first.done, first.failed) == (4, 4, [])
    with ResultsStore(out / "results.sqlite") as store:
        trials, samples = store.frame("trials"), store.frame("samples")
        runs = store.frame("runs")
    assert len(trials) == 4 * 6 and len(samples) == 4 and set(samples["T"]) == {1}
    assert set(trials.reason) <= {"success", "collision_at_start", "nothing_between_fingers",
                                  "dropped_during_lift", "dropped_during_shake", "unstable", "invalid_pose"}
    assert (samples.nfe == 0).all() and samples.emd.notna().all()
    assert json.loads(runs.versions.iloc[0])["pybullet"] != "absent"
    table = _tables(out)
    oracle = table[table.method == "oracle"].sr_mean.mean()
    prior = table[table.method == "prior"].sr_mean.mean()
    assert oracle > prior
    again = run_sweep(_config(tiny_data, out), progress=False)
    assert (again.skipped, again.done) == (4, 0)


def test_interrupted_sweep_resumes_to_the_same_tables(tiny_data, tmp_path):
    full, broken = tmp_path / "full", tmp_path / "broken"
    cfg = dict(methods=("oracle",), seeds=(0, 1))  # 2 objects x 2 seeds = 4 jobs
    run_sweep(_config(tiny_data, full, **cfg), progress=False)

    seen = []

    def interrupt(job):
        seen.append(job)
        if len(seen) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(_config(tiny_data, broken, **cfg), progress=False, on_job=interrupt)
    with ResultsStore(broken / "results.sqlite") as store:
        assert len(store.finished_keys()) == 2
    resumed = run_sweep(_config(tiny_data, broken, **cfg), progress=False)
    assert (resumed.skipped, resumed.done) == (2, 2)
    pd.testing.assert_frame_equal(_tables(full).reset_index(drop=True), _tables(broken).reset_index(drop=True))


def test_changing_the_simulator_starts_new_jobs_and_the_report_uses_only_them(tiny_data, tmp_path):
    out = tmp_path / "run"
    cfg = _config(tiny_data, out, methods=("oracle",), splits=("ood",))
    assert run_sweep(cfg, progress=False).done == 1
    # Grip so weak that nothing holds: the new results must replace, not average with, the old.
    changed = SweepConfig(**{**cfg.__dict__, "sim": cfg.sim.replace(finger_force_per_kg=0.0,
                                                                      finger_force_min=0.0)})
    assert run_sweep(changed, progress=False).done == 1
    frames = load_frames(out / "results.sqlite")
    objects = per_object(frames["trials"], frames["samples"])
    assert objects.grasps.tolist() == [6]
    everything = load_frames(out / "results.sqlite", current_only=False)
    assert len(everything["trials"]) == 12 and len(frames["trials"]) == 6
    old_sr = everything["trials"][~everything["trials"].job_key.isin(frames["trials"].job_key)].success.mean()
    assert objects.success_rate.iloc[0] == frames["trials"].success.mean() != old_sr


def test_a_broken_method_is_recorded_and_the_sweep_goes_on(tiny_data, tmp_path, plugin_factory):
    root = plugin_factory(tmp_path / "plug", "gb_nan", "gb_nan_method", "nan-method")
    module = root / "gb_nan_method.py"
    module.write_text(module.read_text().replace("        return poses\n", "        poses[0, 0, 0] = float('nan')\n        if T == 2:\n            raise RuntimeError('diverged')\n        return poses\n"))
    cfg = _config(tiny_data, tmp_path / "run", methods=("nan-method", "prior"), splits=("ood",))
    result = run_sweep(cfg, progress=False)
    failed = {(j.method, j.T) for j, _ in result.failed}
    assert failed == {("nan-method", 2)} and "diverged" in result.failed[0][1]
    with ResultsStore(cfg.out / "results.sqlite") as store:
        trials = store.frame("trials")
        jobs = store.frame("jobs")
    nan_trials = trials[trials.method == "nan-method"]
    assert (nan_trials[nan_trials.grasp == 0].reason == "invalid_pose").all()
    assert set(jobs.status) == {"done", "failed"}


def test_report_writes_every_file_and_flags_a_partial_store(tiny_data, tmp_path):
    from grasp_bench.reports.report import write_report

    out = tmp_path / "run"
    stop = []

    def interrupt(job):
        stop.append(job)
        if len(stop) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(_config(tiny_data, out, seeds=(0, 1)), progress=False, on_job=interrupt)
    partial = write_report(out)
    assert partial.missing_jobs == 5 and any("no result yet" in n for n in partial.notes)
    run_sweep(_config(tiny_data, out, seeds=(0, 1)), progress=False)
    result = write_report(out)
    assert result.missing_jobs == 0 and result.notes == []
    names = {p.name for p in result.files}
    expected = {"main_table.md", "main_table.csv", "main_table.tex", "latency_table.md", "latency_table.csv",
                "budget_table.csv", "per_object.csv", "failures.csv", "budget_sr.png", "budget_emd.png",
                "budget_latency.png", "pareto.png", "grasps.rrd", "report.md"}
    assert expected <= names
    for name in expected:
        assert (out / "report" / name).stat().st_size > 0
    main = pd.read_csv(out / "report" / "main_table.csv")
    assert main.method.tolist() == ["oracle", "prior"]  # the bounds come last; nothing else ran
    assert "![pareto](pareto.png)" in (out / "report" / "report.md").read_text()


def test_ray_backend_gives_the_same_tables_as_local(tiny_data, tmp_path, monkeypatch):
    pytest.importorskip("ray")
    short = tempfile.mkdtemp(prefix="ray", dir="/tmp")  # AF_UNIX socket paths are limited to 107 bytes
    monkeypatch.setenv("RAY_TMPDIR", short)
    local, distributed = tmp_path / "local", tmp_path / "ray_run"
    run_sweep(_config(tiny_data, local, methods=("oracle",), budgets=(1,)), progress=False)
    run_sweep(_config(tiny_data, distributed, methods=("oracle",), budgets=(1,), backend="ray"), progress=False)
    pd.testing.assert_frame_equal(_tables(local).reset_index(drop=True), _tables(distributed).reset_index(drop=True))
    with ResultsStore(local / "results.sqlite") as a, ResultsStore(distributed / "results.sqlite") as b:
        ta = a.frame("trials").sort_values(["object", "grasp"])
        tb = b.frame("trials").sort_values(["object", "grasp"])
    assert ta.reason.tolist() == tb.reason.tolist()
    shutil.rmtree(short, ignore_errors=True)


_GRADIENT_VELOCITY = '''    needs_grad = {needs_grad}

    def _velocity(self, p, centroid):
        import torch  # one gradient step on an energy, as a Langevin sampler takes
        x = torch.tensor(p, requires_grad=True)
        energy = 0.5 * ((x - torch.tensor(centroid)) ** 2).sum()
        (grad,) = torch.autograd.grad(energy, x)
        return -grad.numpy()
'''


@pytest.mark.parametrize("needs_grad", [True, False])
def test_the_declared_gradient_mode_is_what_the_sweep_latency_and_contract_run(
    needs_grad, tiny_data, tmp_path, plugin_factory
):
    from grasp_bench.bench.testing.contract import contract_observation, run_contract
    from grasp_bench.bench.runner.latency import measure_methods

    name = f"gb_grad_{needs_grad}".lower()  # a module of its own: the import cache keeps the other
    root = plugin_factory(tmp_path / "plug", name, name, "grad-method")
    module = root / f"{name}.py"
    text = module.read_text()
    start, end = text.index("    def _velocity"), text.index("    def _sample")
    module.write_text(text[:start] + _GRADIENT_VELOCITY.format(needs_grad=needs_grad) + "\n" + text[end:])
    cfg = _config(tiny_data, tmp_path / "run", methods=("grad-method",), splits=("ood",), budgets=(1,),
                  grasps=2, workers=1)
    result = run_sweep(cfg, progress=False)
    if needs_grad:  # declared: every path runs it with autograd on
        assert result.failed == [] and result.done == 2
        run_contract("grad-method")
        rows = measure_methods(["grad-method"], (1,), contract_observation(), warmup=1, repeats=1)
        assert {r.T for r in rows} == {1, 4} and all(r.latency_ms_median > 0 for r in rows)
    else:  # undeclared: inference mode everywhere, so every path fails alike (not only latency)
        assert len(result.failed) == 2 and "does not require grad" in result.failed[0][1]
        with pytest.raises(RuntimeError, match="does not require grad"):
            run_contract("grad-method")
        with pytest.raises(RuntimeError, match="does not require grad"):
            measure_methods(["grad-method"], (1,), contract_observation(), warmup=1, repeats=1)
