"""The sweep's results store: one SQLite file (WAL), one transaction per finished job.

A job is (method, T, split, object, seed), keyed by a hash of everything that changes its
result (see `job_key`). A job's trials, its sample row and its `done` mark are written in one
transaction, so a sweep killed at any moment (kill -9 included) leaves either the whole job or
nothing, and rerunning the same command skips exactly the finished jobs.
"""

from __future__ import annotations

import contextlib
import sqlite3
import time
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from grasp_bench.bench.hashing import canonical_json, sha256_json

__all__ = ["job_key", "JobSpec", "TrialRow", "ResultsStore"]

_SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    run_id INTEGER PRIMARY KEY AUTOINCREMENT,
    started REAL NOT NULL,
    config TEXT NOT NULL,          -- the sweep's arguments
    git_revision TEXT,
    versions TEXT NOT NULL,        -- package versions
    checkpoints TEXT NOT NULL,     -- method -> checkpoint sha256
    sim_config TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS planned (
    job_key TEXT PRIMARY KEY,
    run_id INTEGER NOT NULL,
    method TEXT NOT NULL, T INTEGER NOT NULL, split TEXT NOT NULL,
    object TEXT NOT NULL, seed INTEGER NOT NULL
);
CREATE TABLE IF NOT EXISTS jobs (
    job_key TEXT PRIMARY KEY,
    run_id INTEGER NOT NULL,
    method TEXT NOT NULL, T INTEGER NOT NULL, split TEXT NOT NULL,
    object TEXT NOT NULL, seed INTEGER NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('done', 'failed')),
    message TEXT,
    finished REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS trials (
    job_key TEXT NOT NULL REFERENCES jobs(job_key),
    method TEXT NOT NULL, T INTEGER NOT NULL, split TEXT NOT NULL,
    object TEXT NOT NULL, seed INTEGER NOT NULL,
    grasp INTEGER NOT NULL,
    success INTEGER NOT NULL,
    reason TEXT NOT NULL,
    pose BLOB NOT NULL,            -- 16 float64, row-major 4x4, object frame
    PRIMARY KEY (job_key, grasp)
);
CREATE TABLE IF NOT EXISTS samples (
    job_key TEXT PRIMARY KEY REFERENCES jobs(job_key),
    method TEXT NOT NULL, T INTEGER NOT NULL, split TEXT NOT NULL,
    object TEXT NOT NULL, seed INTEGER NOT NULL,
    latency_ms REAL, latency_iqr_ms REAL, nfe INTEGER,
    emd REAL, emd_floor REAL, torch_threads INTEGER
);
"""


def job_key(identity: dict[str, Any]) -> str:
    """sha256 of the canonical JSON of everything that changes a job's result."""
    return sha256_json(identity)


@dataclass(frozen=True)
class JobSpec:
    """One unit of sweep work and the key that identifies its result."""

    method: str
    T: int
    split: str
    object: str
    seed: int
    key: str


@dataclass(frozen=True)
class TrialRow:
    """One simulated grasp of a job."""

    grasp: int
    success: bool
    reason: str
    pose: np.ndarray  # (4, 4)


class ResultsStore:
    """SQLite results store at `path` (created with its tables on first use)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._db = sqlite3.connect(self.path, timeout=60, isolation_level=None)
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=NORMAL")
        self._db.executescript(_SCHEMA)

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> ResultsStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- writing ------------------------------------------------------------------------------
    def start_run(
        self,
        config: dict[str, Any],
        versions: dict[str, str],
        checkpoints: dict[str, str | None],
        sim_config: dict[str, Any],
        git_revision: str | None,
    ) -> int:
        """Record one invocation of a sweep; returns its run id."""
        cur = self._db.execute(
            "INSERT INTO runs (started, config, git_revision, versions, checkpoints, sim_config)"
            " VALUES (?, ?, ?, ?, ?, ?)",
            (time.time(), canonical_json(config), git_revision, canonical_json(versions),
             canonical_json(checkpoints), canonical_json(sim_config)),
        )
        return int(cur.lastrowid)

    def record_plan(self, run_id: int, jobs: Sequence[JobSpec]) -> None:
        """Remember what a sweep set out to do, so a report on a partial store can say what's missing."""
        with self._transaction():
            self._db.executemany(
                "INSERT OR REPLACE INTO planned VALUES (?, ?, ?, ?, ?, ?, ?)",
                [(j.key, run_id, j.method, j.T, j.split, j.object, j.seed) for j in jobs],
            )

    def finished_keys(self) -> set[str]:
        """Keys of jobs that completed; failed jobs are retried by the next sweep."""
        return {row[0] for row in self._db.execute("SELECT job_key FROM jobs WHERE status='done'")}

    def write_job(
        self,
        run_id: int,
        job: JobSpec,
        trials: Sequence[TrialRow],
        sample: dict[str, Any],
    ) -> None:
        """Write a finished job's trials, sample row and `done` mark in one transaction."""
        ident = (job.method, job.T, job.split, job.object, job.seed)
        with self._transaction():
            self._db.execute("DELETE FROM trials WHERE job_key=?", (job.key,))
            self._db.executemany(
                "INSERT INTO trials VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                [
                    (job.key, *ident, t.grasp, int(t.success), t.reason,
                     np.asarray(t.pose, dtype=np.float64).tobytes())
                    for t in trials
                ],
            )
            self._db.execute(
                "INSERT OR REPLACE INTO samples VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (job.key, *ident, sample.get("latency_ms"), sample.get("latency_iqr_ms"),
                 sample.get("nfe"), sample.get("emd"), sample.get("emd_floor"),
                 sample.get("torch_threads")),
            )
            self._mark(run_id, job, "done", None)

    def write_failure(self, run_id: int, job: JobSpec, message: str) -> None:
        """Record that a job failed (its message kept for the summary)."""
        with self._transaction():
            self._mark(run_id, job, "failed", message)

    def _mark(self, run_id: int, job: JobSpec, status: str, message: str | None) -> None:
        self._db.execute(
            "INSERT OR REPLACE INTO jobs VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            (job.key, run_id, job.method, job.T, job.split, job.object, job.seed, status, message,
             time.time()),
        )

    @contextlib.contextmanager
    def _transaction(self) -> Iterator[None]:
        self._db.execute("BEGIN IMMEDIATE")
        try:
            yield
        except BaseException:
            self._db.execute("ROLLBACK")
            raise
        self._db.execute("COMMIT")

    # -- reading ------------------------------------------------------------------------------
    def frame(self, table: str) -> pd.DataFrame:
        """A whole table as a DataFrame (`trials` poses decoded to (4, 4) arrays)."""
        if table not in {"runs", "planned", "jobs", "trials", "samples"}:
            raise ValueError(f"unknown table {table!r}")
        df = pd.read_sql_query(f"SELECT * FROM {table}", self._db)
        if table == "trials" and len(df):
            df["pose"] = [np.frombuffer(b, dtype=np.float64).reshape(4, 4) for b in df["pose"]]
        return df

    def done_jobs(self, keys: Iterable[str] | None = None) -> pd.DataFrame:
        """The finished jobs (optionally only those among `keys`)."""
        jobs = self.frame("jobs")
        jobs = jobs[jobs.status == "done"]
        return jobs if keys is None else jobs[jobs.job_key.isin(set(keys))]
