"""Results store: keys, one-transaction jobs, resume after a crash mid-write."""

import os
import signal
import sqlite3
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from grasp_bench.bench.runner.store import JobSpec, ResultsStore, TrialRow, job_key


def _job(seed=0, object_="obj-a"):
    ident = {"method": "prior", "T": 1, "split": "id", "object": object_, "seed": seed}
    return JobSpec(**ident, key=job_key(ident))


def _trials(n=5):
    return [TrialRow(i, i % 2 == 0, "success" if i % 2 == 0 else "dropped_during_shake", np.eye(4) * (i + 1))
            for i in range(n)]


def test_job_key_is_content_keyed():
    a = job_key({"method": "m", "T": 1, "sim": {"dt": 0.004, "iters": 50}})
    b = job_key({"sim": {"iters": 50, "dt": 0.004}, "T": 1, "method": "m"})
    assert a == b and len(a) == 64
    assert a != job_key({"method": "m", "T": 1, "sim": {"dt": 0.002, "iters": 50}})


def test_write_and_read_back(tmp_path):
    with ResultsStore(tmp_path / "r.sqlite") as store:
        run = store.start_run({"T": [1]}, {"numpy": np.__version__}, {"prior": None}, {"dt": 1}, None)
        job = _job()
        store.write_job(run, job, _trials(), {"latency_ms": 1.5, "nfe": 0, "emd": 0.3})
        assert store.finished_keys() == {job.key}
        trials = store.frame("trials")
        assert len(trials) == 5 and trials.success.sum() == 3
        np.testing.assert_array_equal(trials.pose.iloc[2], np.eye(4) * 3)
        samples = store.frame("samples")
        assert samples.latency_ms.iloc[0] == 1.5 and samples.emd.iloc[0] == 0.3
        assert store.frame("runs").git_revision.isna().all()


def test_rewriting_a_job_does_not_double_count(tmp_path):
    with ResultsStore(tmp_path / "r.sqlite") as store:
        job = _job()
        store.write_job(1, job, _trials(), {})
        store.write_job(1, job, _trials(), {})
        assert len(store.frame("trials")) == 5


def test_failed_jobs_are_recorded_and_retried(tmp_path):
    with ResultsStore(tmp_path / "r.sqlite") as store:
        job = _job()
        store.write_failure(1, job, "ValueError: NaN poses")
        assert store.finished_keys() == set()
        assert store.frame("jobs").message.iloc[0] == "ValueError: NaN poses"
        store.write_job(1, job, _trials(), {})
        assert store.frame("jobs").status.tolist() == ["done"]


def test_an_error_inside_a_job_write_leaves_nothing(tmp_path):
    with ResultsStore(tmp_path / "r.sqlite") as store:
        bad = [TrialRow(0, True, "success", np.eye(4)), TrialRow(0, True, "success", np.eye(4))]
        with pytest.raises(sqlite3.IntegrityError):
            store.write_job(1, _job(), bad, {})  # duplicate (job_key, grasp)
        assert store.finished_keys() == set() and len(store.frame("trials")) == 0


def test_kill_during_writes_keeps_only_whole_jobs(tmp_path):
    """SIGKILL a writer mid-sweep: every job in the store is complete, none half-written."""
    path = tmp_path / "r.sqlite"
    script = textwrap.dedent(f"""
        import numpy as np, sys
        from grasp_bench.bench.runner.store import JobSpec, ResultsStore, TrialRow, job_key
        store = ResultsStore({str(path)!r})
        for seed in range(100000):
            ident = dict(method="prior", T=1, split="id", object="o", seed=seed)
            trials = [TrialRow(i, True, "success", np.eye(4)) for i in range(200)]
            store.write_job(1, JobSpec(**ident, key=job_key(ident)), trials, {{}})
            if seed == 3:
                print("ready", flush=True)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    with ResultsStore(path) as store:
        done = store.finished_keys()
        counts = store.frame("trials").groupby("job_key").size()
        assert len(done) >= 4
        assert set(counts.index) == done and (counts == 200).all()
