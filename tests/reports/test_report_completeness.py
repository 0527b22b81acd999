"""The report on a partial store: failed is not missing, partial rows are marked, writing is atomic."""

import errno

import numpy as np
import pandas as pd
import pytest

from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.runner.store import JobSpec, ResultsStore, TrialRow, job_key
from grasp_bench.reports import plots
from grasp_bench.reports.report import data_label, write_report


def _job(split, obj):
    ident = {"method": "oracle", "T": 1, "split": split, "object": obj, "seed": 0}
    return JobSpec(**ident, key=job_key(ident))


def _store(run_dir, done, failed, planned):
    with ResultsStore(run_dir / "results.sqlite") as store:
        run = store.start_run({"grasps": 2, "seeds": [0], "native_T": {"oracle": 1}}, {}, {}, {}, None)
        store.record_plan(run, [_job(*p) for p in planned])
        for i, p in enumerate(done):
            trials = [TrialRow(g, g <= i, "success" if g <= i else "dropped_during_lift", np.eye(4))
                      for g in range(2)]
            store.write_job(run, _job(*p), trials, {"latency_ms": 1.0, "nfe": 0, "emd": 0.5})
        for p in failed:
            store.write_failure(run, _job(*p), "simulation: WorkerCrashedError: a worker process died")


def test_failed_jobs_are_called_failed_and_partial_rows_are_marked(tmp_path):
    planned = [("id", "a"), ("id", "b"), ("ood", "c"), ("ood", "d")]
    _store(tmp_path, done=[("id", "a"), ("ood", "c")], failed=[("id", "b")], planned=planned)
    result = write_report(tmp_path, recording=False)
    assert (result.missing_jobs, result.failed_jobs) == (1, 1)
    assert result.notes == [
        "1 planned job(s) have no result yet (sweep running or interrupted):",
        "  oracle T=1 ood: 1 missing",
        "1 job(s) failed (messages in failures.csv; a rerun of the sweep retries them):",
        "  oracle T=1 id: 1 failed",
    ]
    main = pd.read_csv(tmp_path / "report" / "main_table.csv")
    assert main["SR ID (%)"].iloc[0] == "50.0 ± 0.0 [1/2 objects]"
    assert main["EMD OOD"].iloc[0].endswith("[1/2 objects]")
    assert "[1/2 objects]" in (tmp_path / "report" / "report.md").read_text()


def test_a_complete_store_has_no_marks(tmp_path):
    _store(tmp_path, done=[("id", "a"), ("id", "b")], failed=[], planned=[("id", "a"), ("id", "b")])
    result = write_report(tmp_path, recording=False)
    assert result.notes == [] and "objects]" not in (tmp_path / "report" / "main_table.md").read_text()


def test_a_report_that_fails_half_way_leaves_the_previous_one(tmp_path, monkeypatch):
    planned = [("id", "a"), ("id", "b")]
    _store(tmp_path, done=[("id", "a")], failed=[], planned=planned)
    write_report(tmp_path, recording=False)
    before = {p.name: p.read_bytes() for p in (tmp_path / "report").iterdir()}
    _store(tmp_path, done=[("id", "a"), ("id", "b")], failed=[], planned=planned)  # new results

    def disk_full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(plots, "pareto_plot", disk_full)  # after the tables are written
    with pytest.raises(GraspBenchError, match=r"report: cannot write the report \(No space left on device\)"):
        write_report(tmp_path, recording=False)  # one line naming the folder, not a raw OSError
    assert {p.name: p.read_bytes() for p in (tmp_path / "report").iterdir()} == before
    assert [p.name for p in tmp_path.iterdir() if not p.name.startswith("results.sqlite")] == ["report"]


def test_a_cell_missing_some_seeds_of_its_objects_says_so():
    from grasp_bench.reports.completeness import mark_partial_rows

    keys = [("id", o, s) for o in "ab" for s in (0, 1)]
    planned = pd.DataFrame([{"method": "m", "T": 1, "split": sp, "object": o, "seed": s} for sp, o, s in keys])
    jobs = planned.iloc[:3].assign(status="done")  # b's seed 1 is not back yet
    budgets = pd.DataFrame([{"method": "m", "T": 1, "split": "id", "objects": 2}])
    main = pd.DataFrame([{"method": "m", "T": 1, "SR ID (%)": "50.0 ± 0.0", "EMD ID": "0.5", "SR REAL (%)": "-"}])
    marked = mark_partial_rows(main, budgets, planned, jobs)
    assert marked["SR ID (%)"].iloc[0] == "50.0 ± 0.0 [3/4 jobs]" and marked["EMD ID"].iloc[0] == "0.5 [3/4 jobs]"
    assert mark_partial_rows(main, budgets, planned)["SR ID (%)"].iloc[0] == "50.0 ± 0.0"  # objects only
    everything = pd.concat([jobs, planned.iloc[3:].assign(status="done")])
    assert mark_partial_rows(main, budgets, planned, everything)["SR ID (%)"].iloc[0] == "50.0 ± 0.0"


def test_many_gaps_are_summed_per_method_and_split():
    from grasp_bench.reports.completeness import completeness_notes

    few = pd.DataFrame([{"method": "m", "T": T, "split": "id"} for T in (1, 2)])
    assert completeness_notes(few, few.iloc[:0]) == ["2 planned job(s) have no result yet (sweep running or "
                                                     "interrupted):", "  m T=1 id: 1 missing", "  m T=2 id: 1 missing"]
    many = pd.DataFrame([{"method": m, "T": T, "split": s} for m in "ab" for T in (1, 2, 5, 10, 20, 40, 70, 100)
                         for s in ("id", "ood") for _ in range(3)])  # fmt: skip
    notes = completeness_notes(many, many.iloc[:0])
    assert notes[0].startswith("96 planned job(s)") and len(notes) == 5
    assert notes[1] == "  a id: 24 missing (T = 1,2,5,10,20,40,70,100)"


def test_a_store_of_several_grasp_counts_says_so(tmp_path):
    _store(tmp_path, done=[("id", "a")], failed=[], planned=[("id", "a"), ("id", "b")])
    with ResultsStore(tmp_path / "results.sqlite") as store:  # a later sweep with --grasps 3
        run = store.start_run({"grasps": 3, "seeds": [0], "native_T": {"oracle": 1}}, {}, {}, {}, None)
        store.record_plan(run, [_job("id", "b")])
        store.write_job(run, _job("id", "b"), [TrialRow(g, True, "success", np.eye(4)) for g in range(3)],
                        {"latency_ms": 1.0, "nfe": 0, "emd": 0.5})
    result = write_report(tmp_path, recording=False)
    assert result.notes == ["the jobs sampled different numbers of grasps (2, 3): latencies, and EMDs above "
                            "all, compare only within one count"]
    assert "Grasps per job: 2/3;" in (tmp_path / "report" / "report.md").read_text()


_EMBEDDED = "the embedded dataset (`bench/data/embedded`)"


@pytest.mark.parametrize("data_dir, label", [
    ("/home/u/grasp-bench/bench/data/embedded", _EMBEDDED),
    ("/usr/lib/python3.11/site-packages/grasp_bench/bench/data/embedded", _EMBEDDED),
    ("/data/acronym", "`/data/acronym`"),
    ("/data/embedded", "`/data/embedded`"),
])
def test_the_report_names_the_embedded_dataset_the_same_on_every_clone(data_dir, label):
    assert data_label(data_dir) == label
