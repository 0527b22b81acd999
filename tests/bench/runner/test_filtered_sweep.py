"""Sweeps through the cloud filter: their own rows, K, survivors and NFE recorded, the shortfall
counted as failures, and every unfiltered job key as it was before filters existed."""

import numpy as np
import pandas as pd
import pytest

from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.core.numerics import numerics_key
from grasp_bench.bench.core.observation import CLOUD_VERSION
from grasp_bench.bench.runner import plan
from grasp_bench.bench.runner.filtering import FILTERED_OUT
from grasp_bench.bench.runner.plan import SweepConfig, planned_jobs
from grasp_bench.bench.runner.store import ResultsStore, job_key
from grasp_bench.bench.runner.sweep import run_sweep
from grasp_bench.reports.report import write_report
from grasp_bench.reports.summary import load_frames, per_budget, per_object, summary_table


def _config(tiny_data, out, **kw):
    base = dict(out=out, methods=("towards-centroid",), budgets=(4,), splits=("ood",), grasps=4, workers=1,
                data=tiny_data, latency_warmup=1, latency_repeats=1, orientation="canonical")
    return SweepConfig(**{**base, **kw})


def test_a_filtered_sweep_records_its_rows_k_survivors_and_nfe(tiny_data, tmp_path, plugin_path):
    config = _config(tiny_data, tmp_path / "run", methods=("towards-centroid", "prior"), splits=("id",),
                     grasps=6, filters=("none", "cloud"), oversample=8, orientation="random")
    result = run_sweep(config, progress=False)
    assert (result.planned, result.done, result.failed) == (4, 4, [])
    with ResultsStore(config.out / "results.sqlite") as store:
        samples = store.frame("samples").set_index("method")
        trials = store.frame("trials")
    plain, filtered = samples.loc["towards-centroid"], samples.loc["towards-centroid+cloud"]
    assert plain.nfe == 4 and filtered.nfe == 8 * 4  # K x the sampler's NFE at T = 4
    assert np.isnan(plain.oversample) and np.isnan(plain.survivors) and filtered.latency_ms > 0
    prior = samples.loc["prior+cloud"]
    assert prior.oversample == 8 and 0 < prior.survivors < 6  # some of the 48 draws pass, too few
    for method, row in samples[samples.oversample.notna()].iterrows():
        mine = trials[trials.method == method].sort_values("grasp")
        assert len(mine) == 6, method  # the SR's denominator is N, whatever survived
        shortfall = max(0, 6 - int(row.survivors))
        assert (mine.reason == FILTERED_OUT).sum() == shortfall, method
        assert mine.reason.iloc[6 - shortfall :].eq(FILTERED_OUT).all()  # the missing grasps come last
        assert not mine.reason.iloc[: 6 - shortfall].eq(FILTERED_OUT).any()  # survivors were simulated
    frames = load_frames(config.out / "results.sqlite")
    table = per_budget(per_object(frames["trials"], frames["samples"]))
    assert set(table.method) == {"towards-centroid", "towards-centroid+cloud", "prior", "prior+cloud"}
    assert "prior+cloud" in summary_table(config.out / "results.sqlite")
    report = write_report(config.out, recording=False)
    main = pd.read_csv(report.folder / "main_table.csv")
    assert {"prior", "prior+cloud", "towards-centroid+cloud"} <= set(main.method)  # rows of their own
    filtered = pd.read_csv(report.folder / "filter_table.csv").set_index("method")
    assert filtered.loc["prior+cloud", "K"] == 8 and filtered.loc["prior+cloud", "short jobs"] == 1
    assert filtered.loc["prior+cloud", "filled %"] == round(100 * prior.survivors / 6, 1)
    effect = pd.read_csv(report.folder / "filter_effect.csv").set_index("method")
    assert set(effect.index) == {"prior", "towards-centroid"} and set(effect["filter"]) == {"cloud"}
    assert effect.loc["prior", "filled %"] == round(100 * prior.survivors / 6, 1)
    assert "## Cloud filter" in (report.folder / "report.md").read_text()


def test_a_filter_with_no_survivors_is_recorded_not_a_crash(tiny_data, tmp_path, plugin_path):
    config = _config(tiny_data, tmp_path / "run", filters=("empty",), oversample=2, filter_min_points=10**6)
    result = run_sweep(config, progress=False)
    assert (result.done, result.failed) == (1, [])
    with ResultsStore(config.out / "results.sqlite") as store:
        samples, trials = store.frame("samples"), store.frame("trials")
    assert samples.survivors.tolist() == [0] and samples.emd.isna().all()
    assert trials.reason.eq(FILTERED_OUT).all() and len(trials) == 4 and not trials.success.any()


def test_unfiltered_job_keys_are_the_keys_made_before_filters_existed(tiny_data, tmp_path, plugin_path):
    out = tmp_path / "run"
    jobs = planned_jobs(_config(tiny_data, out, orientation="random", seeds=(0, 1)))
    m = plan._resolve_methods(_config(tiny_data, out), [])[0]
    manifest = plan.load_manifest(tiny_data)
    digest = plan._object_digest(manifest.files("ood")[0], manifest)
    for job in jobs:  # the identity as plan_jobs wrote it before filters existed
        identity = {"method": job.method, "target": m.entry.target, "checkpoint": None, "T": 4, "split": "ood",
                    "object": job.object, "object_digest": digest, "seed": job.seed, "grasps": 4,
                    "sim": SweepConfig().sim.fingerprint(), "numerics": numerics_key(),
                    "orientation": "random", "cloud": CLOUD_VERSION}  # fmt: skip
        assert job.key == job_key(identity) and job.filter is None
    other = planned_jobs(_config(tiny_data, out, orientation="random", seeds=(0, 1), filters=("none", "cloud"),
                                 oversample=2, filter_margin=0.004, filter_min_points=3))
    assert [j.key for j in other if j.filter is None] == [j.key for j in jobs]
    assert {j.method for j in other if j.filter} == {"towards-centroid+cloud"}


def test_each_filter_setting_keys_its_own_jobs(tiny_data, tmp_path, plugin_path):
    def key(**kw):
        (job,) = planned_jobs(_config(tiny_data, tmp_path / "run", filters=("cloud",), **kw))
        return job.key

    base = key()
    assert len({base, key(oversample=2), key(filter_margin=0.003), key(filter_min_points=2)}) == 4
    (collision,) = planned_jobs(_config(tiny_data, tmp_path / "run", filters=("collision",)))
    assert collision.key != base and collision.method == "towards-centroid+collision"
    assert collision.sampler == "towards-centroid"


@pytest.mark.parametrize("kw, message", [
    (dict(oversample=0), "--oversample must be an integer >= 1, got 0"),
    (dict(oversample="two"), "--oversample must be an integer >= 1, got 'two'"),
    (dict(oversample=300, grasps=4, filters=("cloud",)), "--oversample 300 x --grasps 4 = 1200"),
    (dict(filters=("clod",)), "unknown filter 'clod'. Did you mean 'cloud'?"),
    (dict(filters=("cloud",), filter_margin=-0.001), "margin"),
])
def test_bad_filter_settings_are_refused(kw, message):
    with pytest.raises(GraspBenchError, match=message.replace("?", r"\?")):
        SweepConfig(**kw)
    SweepConfig(oversample=300, grasps=4)  # K alone: no filter, nothing drawn beyond N
