"""The sweep's results store: one SQLite file (WAL), one transaction per finished job.

A job is (method, T, split, object, seed), keyed by a hash of everything that changes its
result (see `job_key`). A job's trials, its sample row and its `done` mark are written in one
transaction, so a sweep killed at any moment (kill -9 included) leaves either the whole job or
nothing, and rerunning the same command skips exactly the finished jobs.

The file carries its format in the SQLite header (`PRAGMA application_id` = "GBRS",
`user_version` = the format version). Any other SQLite file is refused before anything is
written to it. A store made before the marker existed (application id 0 and exactly this
project's tables) is recognised and stamped on first open.

Format 2 added two `samples` columns that qualify a latency: `other_load` (other processes' CPU
use while timing, in cores) and `latency_busy` (1: the machine was busy, the figure may be
inflated). A format-1 store is upgraded in place on first open (the columns are added, empty for
its old rows); a grasp-bench that reads only format 1 then refuses it with "upgrade grasp-bench".
Job keys did not change: a key made before `--orientation` existed is a canonical-orientation
key (see `bench.runner.plan.plan_jobs`).

Format 3 added a `view` column to `planned`, `jobs`, `trials` and `samples`: the index of the
single-view partial cloud a job's method saw (`--observation partial`), NULL for the full
surface cloud. Older rows (upgraded in place) are full-cloud jobs, as they were.

Format 4 added two `samples` columns for jobs run through a cloud filter (`--filter`,
`bench.runner.filtering`): `oversample` (K: the method drew K x N grasps) and `survivors` (how
many of them the filter kept, before the first N were taken); both NULL for unfiltered jobs and
for older rows, which are unfiltered. Unfiltered job keys did not change.
"""

from __future__ import annotations

import contextlib
import random
import sqlite3
import time
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from grasp_bench.bench.runner.locks import exclusive_lock
from grasp_bench.bench.runner.store_files import (
    StoreAccessError,
    StoreBusyError,
    StoreFormatError,
    StoreUpgradeNeeded,
    access_error,
    check_header,
    connect_readonly,
)
from grasp_bench.bench.core.hashing import canonical_json, sha256_json

__all__ = [
    "APPLICATION_ID",
    "FORMAT_VERSION",
    "JobSpec",
    "ResultsStore",
    "StoreAccessError",
    "StoreBusyError",
    "StoreFormatError",
    "StoreUpgradeNeeded",
    "TrialRow",
    "canonical_json",
    "job_key",
    "one_sweep_at_a_time",
]

APPLICATION_ID = int.from_bytes(b"GBRS", "big")  # grasp-bench results store
FORMAT_VERSION = 4
_TABLES = frozenset({"runs", "planned", "jobs", "trials", "samples"})
_LOCKED_RETRY_S = 60.0  # how long opening retries while another process holds the file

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
    object TEXT NOT NULL, seed INTEGER NOT NULL,
    view INTEGER                   -- partial view index, NULL for the full cloud
);
CREATE TABLE IF NOT EXISTS jobs (
    job_key TEXT PRIMARY KEY,
    run_id INTEGER NOT NULL,
    method TEXT NOT NULL, T INTEGER NOT NULL, split TEXT NOT NULL,
    object TEXT NOT NULL, seed INTEGER NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('done', 'failed')),
    message TEXT,
    finished REAL NOT NULL,
    view INTEGER
);
CREATE TABLE IF NOT EXISTS trials (
    job_key TEXT NOT NULL REFERENCES jobs(job_key),
    method TEXT NOT NULL, T INTEGER NOT NULL, split TEXT NOT NULL,
    object TEXT NOT NULL, seed INTEGER NOT NULL,
    grasp INTEGER NOT NULL,
    success INTEGER NOT NULL,
    reason TEXT NOT NULL,
    pose BLOB NOT NULL,            -- 16 float64, row-major 4x4, object frame
    view INTEGER,
    PRIMARY KEY (job_key, grasp)
);
CREATE TABLE IF NOT EXISTS samples (
    job_key TEXT PRIMARY KEY REFERENCES jobs(job_key),
    method TEXT NOT NULL, T INTEGER NOT NULL, split TEXT NOT NULL,
    object TEXT NOT NULL, seed INTEGER NOT NULL,
    latency_ms REAL, latency_iqr_ms REAL, nfe INTEGER,
    emd REAL, emd_floor REAL, torch_threads INTEGER,
    other_load REAL, latency_busy INTEGER,
    view INTEGER,
    oversample INTEGER, survivors INTEGER  -- filtered jobs only: K, grasps the filter kept of K N
);
"""
# Columns added after format 1: (table, column, type), added to an older store on first open,
# in this order (each goes to the end of its table, where the schema above has it).
_ADDED_COLUMNS = (("samples", "other_load", "REAL"), ("samples", "latency_busy", "INTEGER"),
                  *((table, "view", "INTEGER") for table in ("planned", "jobs", "trials", "samples")),
                  ("samples", "oversample", "INTEGER"), ("samples", "survivors", "INTEGER"))
_LATENCY_COLUMNS = ("latency_ms", "latency_iqr_ms", "torch_threads", "other_load", "latency_busy")
_SAMPLE_COLUMNS = ("job_key", "method", "T", "split", "object", "seed", "view", "nfe", "emd",
                   "emd_floor", *_LATENCY_COLUMNS, "oversample", "survivors")


def job_key(identity: dict[str, Any]) -> str:
    """sha256 of the canonical JSON of everything that changes a job's result."""
    return sha256_json(identity)


@dataclass(frozen=True)
class JobSpec:
    """One unit of sweep work and the key that identifies its result.

    `orientation` is how the object is presented (`bench.runner.orientation`: "random" or
    "canonical"); it is part of `key`, so runs of the two modes never share results. `view` is
    the single-view partial cloud the method sees (an index into the object's stored views), or
    None for the full surface cloud; a partial job's key includes it.
    """

    method: str
    T: int
    split: str
    object: str
    seed: int
    key: str
    orientation: str = "canonical"
    view: int | None = None
    filter: str | None = None

    @property
    def sampler(self) -> str:
        """The row whose sampler draws this job's grasps: the method, or `METHOD@STEP` of a
        series (`bench.runner.series`), without the `+FILTER` of a filtered row."""
        return self.method.removesuffix(f"+{self.filter}") if self.filter else self.method


@dataclass(frozen=True)
class TrialRow:
    """One simulated grasp of a job."""

    grasp: int
    success: bool
    reason: str
    pose: np.ndarray  # (4, 4)


def one_sweep_at_a_time(store_path: str | Path) -> contextlib.AbstractContextManager[None]:
    """Hold `<store>.lock` (an advisory `flock`, `bench.runner.locks`) for the block; raise if another
    process holds it.

    Two sweeps on one store would both run every job and time latencies while the other loads
    the CPU, so the second one stops before doing anything. The kernel releases the lock when
    its holder ends, however it ends (kill -9 included), so a crashed sweep never blocks a rerun.
    The lock file must be a regular file of this user: a link or anything else there is refused.
    """
    return exclusive_lock(Path(f"{store_path}.lock"), lambda holder: StoreBusyError(
        f"{store_path} is in use by another sweep (pid {holder}); run one sweep per store: "
        "wait for it to finish, or give this one another --out"))


def _retry_while_locked(action: Any) -> Any:
    """Run `action()`, retrying for a while when SQLite says another process holds the file.

    The busy timeout covers ordinary writes, but not every lock SQLite takes while a new file
    is created and switched to WAL by several processes at once: those return "database is
    locked" at once, so they are retried here with a short random back-off.
    """
    deadline = time.monotonic() + _LOCKED_RETRY_S
    while True:
        try:
            return action()
        except sqlite3.OperationalError as exc:
            if "locked" not in str(exc) or time.monotonic() > deadline:
                raise
            time.sleep(random.uniform(0.005, 0.05))


def _sql_value(value: Any) -> Any:
    """A sample value as SQLite stores it (booleans as 0/1, numpy scalars as Python numbers)."""
    if isinstance(value, (bool, np.bool_)):
        return int(value)
    return value.item() if isinstance(value, np.generic) else value


class ResultsStore:
    """SQLite results store at `path` (created with its tables on first use).

    With `readonly`, the file is only read (nothing is created, upgraded or written, so a store
    on read-only media can be reported on); a file that would need tables, a marker or an
    upgrade is refused with `StoreUpgradeNeeded`.

    Raises:
        StoreFormatError: `path` is another kind of file, or another program's SQLite file;
            it is left exactly as it was.
        StoreAccessError: the file cannot be read or written (read-only media, a full disk,
            an I/O error).
    """

    def __init__(self, path: str | Path, readonly: bool = False) -> None:
        self.path = Path(path)
        self.readonly = readonly
        check_header(self.path, readonly)
        try:
            if readonly:
                self._db = connect_readonly(self.path)
            else:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                self._db = sqlite3.connect(self.path, timeout=60, isolation_level=None)
        except OSError as exc:
            raise StoreAccessError(f"{self.path}: cannot open the results store ({exc.strerror or exc})") from None
        except sqlite3.OperationalError as exc:
            raise access_error(self.path, exc) from None
        except sqlite3.DatabaseError as exc:
            raise StoreFormatError(f"{self.path}: not a grasp-bench results store ({exc})") from None
        try:
            if readonly:
                if _retry_while_locked(self._format_check):
                    raise StoreUpgradeNeeded(f"{self.path}: a results store that must be upgraded before "
                                             "it is read; open it where it can be written")
                return
            _retry_while_locked(self._format_check)  # read-only: a foreign file is refused as is
            _retry_while_locked(self._create)
            _retry_while_locked(lambda: self._db.execute("PRAGMA journal_mode=WAL"))
            self._db.execute("PRAGMA synchronous=NORMAL")
        except sqlite3.OperationalError as exc:
            self._db.close()
            raise access_error(self.path, exc) from None
        except BaseException:
            self._db.close()
            raise

    def _format_check(self) -> bool:
        """True when the file still needs its tables and marker (new, or made before the marker)."""
        try:
            app_id = self._db.execute("PRAGMA application_id").fetchone()[0]
            version = self._db.execute("PRAGMA user_version").fetchone()[0]
            tables = {r[0] for r in self._db.execute(
                "SELECT name FROM sqlite_master WHERE type='table' AND name NOT LIKE 'sqlite_%'")}
        except sqlite3.OperationalError:
            raise  # locked, a full disk, an I/O error: the file may well be a store
        except sqlite3.DatabaseError as exc:  # not a database, or a corrupt one
            raise StoreFormatError(f"{self.path}: not a grasp-bench results store ({exc})") from exc
        if app_id == APPLICATION_ID:
            if version > FORMAT_VERSION:
                raise StoreFormatError(
                    f"{self.path}: results store of format {version}, newer than this grasp-bench "
                    f"reads ({FORMAT_VERSION}); upgrade grasp-bench"
                )
            return version < FORMAT_VERSION or not _TABLES <= tables
        if app_id == 0 and (not tables or tables == _TABLES):
            if self.readonly and not tables:
                raise StoreFormatError(f"{self.path}: an SQLite file without tables, not a grasp-bench "
                                       "results store (no sweep has written it)")
            return True  # a new file, or a store written before the format marker
        listed = ", ".join(sorted(tables)) or "none"
        raise StoreFormatError(
            f"{self.path}: an SQLite file that is not a grasp-bench results store (tables: "
            f"{listed}); refusing to write to it. Give the sweep another --out."
        )

    def _create(self) -> None:
        """Tables and format marker, in one transaction (concurrent creators take turns)."""
        if not self._format_check():
            return
        with self._transaction():
            if not self._format_check():  # another process finished it meanwhile
                return
            for statement in _SCHEMA.split(";"):
                if statement.strip():
                    self._db.execute(statement)
            for table, column, kind in _ADDED_COLUMNS:  # an older store's tables predate them
                present = {r[1] for r in self._db.execute(f"PRAGMA table_info({table})")}
                if column not in present:
                    self._db.execute(f"ALTER TABLE {table} ADD COLUMN {column} {kind}")
            self._db.execute(f"PRAGMA application_id = {APPLICATION_ID}")
            self._db.execute(f"PRAGMA user_version = {FORMAT_VERSION}")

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
                "INSERT OR REPLACE INTO planned VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                [(j.key, run_id, j.method, j.T, j.split, j.object, j.seed, j.view) for j in jobs],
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
                "INSERT INTO trials VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                [
                    (job.key, *ident, t.grasp, int(t.success), t.reason,
                     np.asarray(t.pose, dtype=np.float64).tobytes(), job.view)
                    for t in trials
                ],
            )
            values = {"job_key": job.key, "view": job.view,
                      **dict(zip(("method", "T", "split", "object", "seed"), ident))}
            self._db.execute(
                f"INSERT OR REPLACE INTO samples ({', '.join(_SAMPLE_COLUMNS)})"
                f" VALUES ({', '.join('?' * len(_SAMPLE_COLUMNS))})",
                [values[c] if c in values else _sql_value(sample.get(c)) for c in _SAMPLE_COLUMNS],
            )
            self._mark(run_id, job, "done", None)

    def keys_without_latency(self, keys: Iterable[str]) -> set[str]:
        """Those of `keys` whose sample row has no latency (its timing failed or never ran)."""
        rows = self._db.execute("SELECT job_key FROM samples WHERE latency_ms IS NULL").fetchall()
        return {r[0] for r in rows} & set(keys)

    def set_latency(self, key: str, latency: dict[str, Any]) -> None:
        """Fill in a finished job's latency columns (`latency_ms`, `latency_iqr_ms`, `torch_threads`,
        `other_load`, `latency_busy`; a missing one is left empty)."""
        with self._transaction():
            self._db.execute(
                f"UPDATE samples SET {', '.join(f'{c}=?' for c in _LATENCY_COLUMNS)} WHERE job_key=?",
                [*(_sql_value(latency.get(c)) for c in _LATENCY_COLUMNS), key],
            )

    def write_failure(self, run_id: int, job: JobSpec, message: str) -> None:
        """Record that a job failed (its message kept for the summary)."""
        with self._transaction():
            self._mark(run_id, job, "failed", message)

    def _mark(self, run_id: int, job: JobSpec, status: str, message: str | None) -> None:
        self._db.execute(
            "INSERT OR REPLACE INTO jobs VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            (job.key, run_id, job.method, job.T, job.split, job.object, job.seed, status, message,
             time.time(), job.view),
        )

    @contextlib.contextmanager
    def _transaction(self) -> Iterator[None]:
        """BEGIN IMMEDIATE ... COMMIT, rolled back on any exception; a full disk or an I/O error
        becomes a `StoreAccessError` line ("locked" stays an OperationalError, for retries)."""
        try:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                yield
            except BaseException:
                with contextlib.suppress(sqlite3.Error):  # a failed statement may have ended it
                    self._db.execute("ROLLBACK")
                raise
            self._db.execute("COMMIT")
        except sqlite3.OperationalError as exc:
            if self._db.in_transaction:
                with contextlib.suppress(sqlite3.Error):
                    self._db.execute("ROLLBACK")
            if "locked" in str(exc):
                raise
            raise access_error(self.path, exc) from None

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
