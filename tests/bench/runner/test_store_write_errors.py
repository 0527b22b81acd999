"""A write error in the middle of a sweep (a full disk, a file-size limit): one line, exit status
2, the jobs written before it kept whole, the store still opens, and the same command run again
completes the sweep."""

from __future__ import annotations

import os
import resource
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from grasp_bench.bench import cli
from grasp_bench.bench.runner.store import ResultsStore

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="uses RLIMIT_FSIZE")

ENV = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "TQDM_DISABLE": "1"}
SEEDS = "0,1,2,3,4,5"


def _argv(data: Path, out: Path) -> list[str]:
    return ["sweep", "--methods", "oracle", "--split", "ood", "--seeds", SEEDS, "--grasps", "12", "--T", "1",
            "--workers", "1", "--latency-repeats", "1", "--data", str(data), "--out", str(out), "--no-progress"]


def _check_store(path: Path) -> set[str]:
    """The finished jobs of a store that must open and pass SQLite's integrity check."""
    with ResultsStore(path) as store:
        assert store._db.execute("PRAGMA integrity_check").fetchone() == ("ok",)
        done = store.finished_keys()
        jobs = store.frame("jobs")
        trials = store.frame("trials")
    assert set(trials.job_key) == done and (jobs.status == "done").sum() == len(done)  # no half job
    return done


def _resumes(tiny_data: Path, run: Path, capsys, kept: int, subprocess_: bool = False) -> None:
    """The same sweep again completes the store; in a subprocess where the first run was one, so
    that both key their jobs alike (a process that imported torch before the numerics pin keys
    its jobs to its CPU)."""
    if subprocess_:
        proc = subprocess.run([sys.executable, "-m", "grasp_bench.bench", *_argv(tiny_data, run)], env=ENV,
                              capture_output=True, text=True, timeout=120)  # fmt: skip
        code, out, err = proc.returncode, proc.stdout, proc.stderr
    else:
        code = cli.main(_argv(tiny_data, run))
        out, err = capsys.readouterr()
    assert code == 0, err
    assert f"6 planned, {kept} already done, {6 - kept} run now, 0 failed" in out
    assert len(_check_store(run / "results.sqlite")) == 6


def test_a_file_size_limit_mid_sweep_is_one_line_and_the_rerun_completes(tiny_data, tmp_path, capsys):
    run = tmp_path / "run"
    limit = 64 * 1024  # the new store and its first jobs fit; the write-ahead log soon passes it

    def limited() -> None:  # Python ignores SIGXFSZ, so a write past the limit fails with EFBIG
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    proc = subprocess.run([sys.executable, "-m", "grasp_bench.bench", *_argv(tiny_data, run)], env=ENV,
                          preexec_fn=limited, capture_output=True, text=True, timeout=120)  # noqa: PLW1509
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert "results.sqlite: cannot use the results store (disk I/O error); the store keeps every job" in proc.stderr
    assert "rerun the same command to resume" in proc.stderr and "Traceback" not in proc.stderr
    kept = len(_check_store(run / "results.sqlite"))
    assert kept < 6
    _resumes(tiny_data, run, capsys, kept, subprocess_=True)


def test_a_full_disk_on_the_third_job_keeps_two_and_the_rerun_completes(tiny_data, tmp_path, capsys, monkeypatch):
    run = tmp_path / "run"
    marks: list[str] = []
    real_mark = ResultsStore._mark

    def fills_the_disk(self, run_id, job, status, message):
        marks.append(status)
        if marks.count("done") == 3:  # the job's trials are in its open transaction: rolled back whole
            raise sqlite3.OperationalError("database or disk is full")
        return real_mark(self, run_id, job, status, message)

    monkeypatch.setattr(ResultsStore, "_mark", fills_the_disk)
    assert cli.main(_argv(tiny_data, run)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot use the results store (database or disk is full); the store keeps" in err
    assert len(_check_store(run / "results.sqlite")) == 2
    monkeypatch.setattr(ResultsStore, "_mark", real_mark)
    _resumes(tiny_data, run, capsys, 2)
