"""`report --compare A B` on stores written directly: what it pairs, counts, refuses."""

from __future__ import annotations

import sqlite3

import numpy as np
import pytest

from grasp_bench.bench.cli import main
from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.runner.store import FORMAT_VERSION, JobSpec, ResultsStore, TrialRow, job_key
from grasp_bench.reports.compare import compare_stores

MACHINE = {"cpu": "x", "cpu_capability": "DEFAULT", "blas": "mkl", "mkl": "2024", "mkl_branch": "COMPATIBLE",
           "torch": "2.13.0", "torch_git": "abc", "mode": "pinned"}


def _job(obj: str, key_extra: str = "") -> JobSpec:
    ident = {"method": "prior", "T": 1, "split": "id", "object": obj, "seed": 0}
    return JobSpec(**ident, key=job_key({**ident, "extra": key_extra}))


def _trials(successes, shift: float = 0.0, reasons=None) -> list[TrialRow]:
    reasons = reasons or ["success" if s else "slipped" for s in successes]
    return [TrialRow(i, s, r, np.eye(4) + shift) for i, (s, r) in enumerate(zip(successes, reasons))]


def _store(path, jobs, manifest="m1", machine=MACHINE):
    """A store holding `jobs`: [(JobSpec, trials, emd)]."""
    with ResultsStore(path) as store:
        run = store.start_run({"manifest_hash": manifest, "data_dir": "data", "numerics": machine}, {}, {}, {},
                              None)
        store.record_plan(run, [j for j, _, _ in jobs])
        for job, trials, emd in jobs:
            store.write_job(run, job, trials, {"emd": emd, "nfe": 1, "latency_ms": np.random.rand()})
    return path


def test_identical_stores_ignore_latency(tmp_path):
    jobs = [(_job("a"), _trials([1, 0, 1]), 0.5), (_job("b"), _trials([0, 0]), None)]
    c = compare_stores(_store(tmp_path / "a.sqlite", jobs), _store(tmp_path / "b.sqlite", jobs))
    assert c.identical and c.common == 2 and not c.machines_differ
    assert c.lines()[-1] == "identical"


def test_flips_reasons_poses_and_emd_are_each_counted(tmp_path):
    a = _store(tmp_path / "a.sqlite", [(_job("a"), _trials([1, 0, 1]), 0.5), (_job("b"), _trials([0, 0]), 0.2),
                                       (_job("c"), _trials([1]), 0.1), (_job("d"), _trials([1]), 0.1)])
    b = _store(tmp_path / "b.sqlite", [
        (_job("a"), _trials([1, 1, 1]), 0.5),  # one verdict flipped
        (_job("b"), _trials([0, 0], reasons=["slipped", "collision_at_start"]), 0.2),  # another reason
        (_job("c"), _trials([1], shift=1e-12), 0.1),  # a pose moved in its last bits
        (_job("d"), _trials([1]), 0.1000001),  # another EMD
    ], machine={**MACHINE, "cpu_capability": "AVX2"})
    c = compare_stores(a, b)
    by_object = {d.job["object"]: d for d in c.differing}
    assert set(by_object) == {"a", "b", "c", "d"} and not c.identical and c.machines_differ
    assert by_object["a"].verdicts == 1 and by_object["a"].sr_delta == pytest.approx(1 / 3)
    assert by_object["b"].verdicts == 0 and by_object["b"].reasons == 1
    assert by_object["c"].poses == 1 and 0 < by_object["c"].pose_delta < 1e-11
    assert by_object["d"].emd_delta == pytest.approx(1e-7)
    text = "\n".join(c.lines())
    assert "largest SR difference: +33.3 points" in text and "prior T=1 id/a seed=0" in text
    assert "1 of 7 verdicts flipped" in text and "machines differ" in text


def test_jobs_only_in_one_store_and_jobs_under_other_keys(tmp_path):
    a = _store(tmp_path / "a.sqlite", [(_job("a"), _trials([1]), 0.1), (_job("b"), _trials([1]), 0.1)])
    b = _store(tmp_path / "b.sqlite", [(_job("a", key_extra="new checkpoint"), _trials([1]), 0.1),
                                       (_job("c"), _trials([0]), 0.1)])
    c = compare_stores(a, b)
    assert c.common == 1 and c.rekeyed == 1 and not c.differing
    assert list(c.only_a.object) == ["b"] and list(c.only_b.object) == ["c"] and not c.identical
    assert "jobs only in A: 1 (prior T=1 id/b seed=0)" in c.lines()


def test_superseded_jobs_are_not_compared(tmp_path):
    path = _store(tmp_path / "a.sqlite", [(_job("a"), _trials([0]), 0.1)])
    with ResultsStore(path) as store:  # a later sweep replanned the object under a new key
        run = store.start_run({"manifest_hash": "m1"}, {}, {}, {}, None)
        job = _job("a", key_extra="v2")
        store.record_plan(run, [job])
        store.write_job(run, job, _trials([1]), {"emd": 0.1})
    b = _store(tmp_path / "b.sqlite", [(_job("a", key_extra="v2"), _trials([1]), 0.1)])
    c = compare_stores(path, b)
    assert c.identical and c.common == 1 and c.rekeyed == 0


def test_the_cli_exit_status(tmp_path, capsys):
    jobs = [(_job("a"), _trials([1, 0]), 0.5)]
    a, b = _store(tmp_path / "a.sqlite", jobs), _store(tmp_path / "b.sqlite", [(_job("a"), _trials([1, 1]), 0.5)])
    (tmp_path / "run").mkdir()
    _store(tmp_path / "run" / "results.sqlite", jobs)
    assert main(["report", "--compare", str(a), str(tmp_path / "run")]) == 0
    assert main(["report", "--compare", str(a), str(b)]) == 1
    assert capsys.readouterr().out.strip().endswith("differ")


def test_a_missing_store_is_one_line(tmp_path, capsys):
    a = _store(tmp_path / "a.sqlite", [])
    assert main(["report", "--compare", str(a), str(tmp_path / "nowhere")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nowhere" in err[0] and "no results store" in err[0]


def test_stores_of_different_datasets_are_refused(tmp_path):
    a = _store(tmp_path / "a.sqlite", [(_job("a"), _trials([1]), 0.1)], manifest="aaaa")
    b = _store(tmp_path / "b.sqlite", [(_job("a"), _trials([1]), 0.1)], manifest="bbbb")
    with pytest.raises(GraspBenchError, match="different datasets.*aaaa.*bbbb"):
        compare_stores(a, b)


def test_stores_of_different_formats_are_refused(tmp_path):
    a = _store(tmp_path / "a.sqlite", [(_job("a"), _trials([1]), 0.1)])
    b = _store(tmp_path / "b.sqlite", [(_job("a"), _trials([1]), 0.1)])
    db = sqlite3.connect(b)
    db.execute("PRAGMA user_version = 2")
    db.close()
    with pytest.raises(GraspBenchError, match=f"format {FORMAT_VERSION}.*format 2"):
        compare_stores(a, b)


def test_a_file_that_is_not_a_store_is_refused(tmp_path):
    a = _store(tmp_path / "a.sqlite", [])
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(GraspBenchError, match="not a grasp-bench results store"):
        compare_stores(a, tmp_path / "notes.txt")


def test_the_report_names_the_numerics_and_the_noise_floor():
    import json

    import pandas as pd

    from grasp_bench.reports.provenance import CROSS_CPU_SPREAD, numerics_line

    pinned = pd.DataFrame({"config": [json.dumps({"numerics": MACHINE})]})
    assert numerics_line(pinned).startswith("Numerics: pinned") and "noise floor" not in numerics_line(pinned).lower()
    native = pd.DataFrame({"config": [json.dumps({"numerics": {**MACHINE, "mode": "native"}}), json.dumps({})]})
    line = numerics_line(native)
    assert "depend on the CPU" in line and f"up to {CROSS_CPU_SPREAD['sr_points']} points" in line
    assert "not recorded" not in line  # one run says which CPU; the other said nothing
