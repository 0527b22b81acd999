"""Job-by-job differences of two results stores (`grasp-bench report --compare A B`).

Two stores are matched job by job on (method, T, split, object, seed, view), each store's job
taken under the key it was last planned with. The same key in both must hold the same trials (a
key hashes everything that should decide a job's result); paired jobs under different keys
(another checkpoint, dataset file, simulator setting or numerics) are compared as well, which
is how a change shows whether it moved any result. The comparison lists the jobs
only one store holds, and, for the jobs both hold, those whose trials differ in their verdicts,
failure reasons, poses (bit for bit) or EMD; the largest difference of each; and whether the
machines (CPU, ATen kernels, BLAS, torch build) that computed them differ. Latency is left out:
it is a property of the machine, not of the job.
"""

from __future__ import annotations

import json
import sqlite3
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.runner.store import ResultsStore, StoreUpgradeNeeded
from grasp_bench.reports.summary import current_keys

__all__ = ["JobDifference", "StoreComparison", "compare_stores", "store_path"]

_JOB_COLUMNS = ["method", "T", "split", "object", "seed", "view"]
_LISTED = 5  # jobs named per list before "... and k more"


@dataclass(frozen=True)
class JobDifference:
    """One job both stores hold whose trials differ.

    `verdicts` counts grasps whose success differs, `reasons` those whose failure reason differs
    (verdict flips included), `poses` those whose stored pose differs in any bit; `pose_delta` is
    the largest absolute difference of a pose entry (metres or rotation-matrix units)."""

    key: str
    job: dict
    sr_a: float
    sr_b: float
    verdicts: int
    reasons: int
    poses: int
    pose_delta: float
    emd_a: float | None
    emd_b: float | None
    grasps_a: int
    grasps_b: int

    @property
    def sr_delta(self) -> float:
        return self.sr_b - self.sr_a

    @property
    def emd_delta(self) -> float:
        if self.emd_a is None or self.emd_b is None:
            return 0.0 if self.emd_a == self.emd_b else float("inf")
        return self.emd_b - self.emd_a

    def label(self) -> str:
        j = self.job
        view = "" if j.get("view") is None or pd.isna(j["view"]) else f" view={int(j['view'])}"
        return f"{j['method']} T={j['T']} {j['split']}/{j['object']} seed={j['seed']}{view}"


@dataclass
class StoreComparison:
    """The outcome of `compare_stores`: empty `only_a`, `only_b` and `differing` mean identical."""

    a: Path
    b: Path
    common: int
    only_a: pd.DataFrame
    only_b: pd.DataFrame
    rekeyed: int = 0  # jobs paired by (method, T, split, object, seed, view) whose keys differ
    differing: list[JobDifference] = field(default_factory=list)
    machines_a: list[dict] = field(default_factory=list)
    machines_b: list[dict] = field(default_factory=list)
    per_cell: pd.DataFrame | None = None  # (method, T, split) -> SR of both and verdict flips

    @property
    def identical(self) -> bool:
        return self.only_a.empty and self.only_b.empty and not self.differing

    @property
    def machines_differ(self) -> bool:
        return _machine_set(self.machines_a) != _machine_set(self.machines_b)

    def lines(self) -> list[str]:
        """The comparison as a user reads it, most important first."""
        out = [f"A: {self.a}", f"B: {self.b}", _machines_line(self)]
        out += [f"jobs in both: {self.common}" + (f" ({self.rekeyed} under other keys: their inputs or "
                                                  "numerics differ)" if self.rekeyed else ""),
                *_listed("jobs only in A", self.only_a), *_listed("jobs only in B", self.only_b)]
        flips = sum(d.verdicts for d in self.differing)
        trials = int(self.per_cell["trials"].sum()) if self.per_cell is not None and len(self.per_cell) else 0
        out.append(f"jobs whose trials differ: {len(self.differing)} of {self.common} "
                   f"({flips} of {trials} verdicts flipped, "
                   f"{sum(1 for d in self.differing if d.reasons)} with other failure reasons, "
                   f"{sum(1 for d in self.differing if d.poses)} with other poses, "
                   f"{sum(1 for d in self.differing if d.emd_delta != 0)} with another EMD)")
        if self.differing:
            out += _largest_lines(self.differing)
            out += _cell_lines(self.per_cell)
        out.append("identical" if self.identical else "differ")
        return out


def store_path(where: str | Path) -> Path:
    """A run folder's `results.sqlite`, or the named file itself."""
    where = Path(where)
    return where / "results.sqlite" if where.is_dir() else where


def compare_stores(a: str | Path, b: str | Path) -> StoreComparison:
    """Compare the finished jobs of two stores (run folders or `results.sqlite` files).

    Raises:
        GraspBenchError: a store is missing or not a store, the two are of different formats,
            or they were swept on different datasets (one line naming the difference).
    """
    path_a, path_b = store_path(a), store_path(b)
    _same_format(path_a, path_b)
    frames_a, frames_b = _read(path_a), _read(path_b)
    _same_dataset(path_a, frames_a["runs"], path_b, frames_b["runs"])
    jobs_a, jobs_b = _current_jobs(frames_a), _current_jobs(frames_b)
    pairs = jobs_a.merge(jobs_b, on=_JOB_COLUMNS, suffixes=("_a", "_b"))
    paired_a, paired_b = set(pairs.job_key_a), set(pairs.job_key_b)
    result = StoreComparison(
        a=path_a, b=path_b, common=len(pairs),
        only_a=jobs_a[~jobs_a.job_key.isin(paired_a)], only_b=jobs_b[~jobs_b.job_key.isin(paired_b)],
        rekeyed=int((pairs.job_key_a != pairs.job_key_b).sum()),
        machines_a=_machines(frames_a["runs"]), machines_b=_machines(frames_b["runs"]),
    )
    trials_a, trials_b = _trials_by_job(frames_a["trials"], paired_a), _trials_by_job(frames_b["trials"], paired_b)
    emd_a, emd_b = _emd_by_job(frames_a["samples"]), _emd_by_job(frames_b["samples"])
    cells: dict[tuple, list[float]] = {}
    for pair in pairs.itertuples(index=False):
        job = {c: getattr(pair, c) for c in _JOB_COLUMNS}
        key_a, key_b = pair.job_key_a, pair.job_key_b
        diff = _job_difference(key_a, job, trials_a.get(key_a), trials_b.get(key_b), emd_a.get(key_a),
                               emd_b.get(key_b))
        cell = cells.setdefault((job["method"], job["T"], job["split"]), [0, 0, 0, 0])
        cell[0] += diff.sr_a * diff.grasps_a
        cell[1] += diff.sr_b * diff.grasps_b
        cell[2] += diff.verdicts
        cell[3] += max(diff.grasps_a, diff.grasps_b)
        if _differs(diff):
            result.differing.append(diff)
    result.per_cell = pd.DataFrame(
        [(*k, v[0] / max(v[3], 1), v[1] / max(v[3], 1), v[2], v[3]) for k, v in sorted(cells.items())],
        columns=["method", "T", "split", "sr_a", "sr_b", "flips", "trials"])
    return result


def _current_jobs(frames: dict[str, pd.DataFrame]) -> pd.DataFrame:
    """The finished job of each (method, T, split, object, seed, view) under the key it was last
    planned with (`summary.current_keys`): superseded results of a store are not compared."""
    jobs = frames["jobs"]
    current = current_keys(frames["planned"]) if len(frames["planned"]) else set(jobs.job_key)
    jobs = jobs[jobs.job_key.isin(current)].copy()
    jobs["view"] = jobs["view"].astype("Int64") if "view" in jobs else pd.array([pd.NA] * len(jobs), "Int64")
    return jobs[["job_key", *_JOB_COLUMNS]].reset_index(drop=True)


def _same_format(a: Path, b: Path) -> None:
    formats = {p: _format_version(p) for p in (a, b)}
    if formats[a] != formats[b]:
        raise GraspBenchError(f"{a} is a results store of format {formats[a]}, {b} of format {formats[b]}: "
                              "compare stores of one format (a sweep on the older one upgrades it)")


def _format_version(path: Path) -> int:
    """The store's format (SQLite `user_version`), after refusing what is not a store: a missing
    file, another program's file, a store newer than this grasp-bench."""
    try:
        ResultsStore(path, readonly=True).close()
    except StoreUpgradeNeeded:
        pass  # an older format: named by its number, beside the other store's
    db = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True)
    try:
        return int(db.execute("PRAGMA user_version").fetchone()[0])
    finally:
        db.close()


def _read(path: Path) -> dict[str, pd.DataFrame]:
    with ResultsStore(path, readonly=True) as store:
        jobs = store.done_jobs()
        return {"runs": store.frame("runs"), "jobs": jobs, "planned": store.frame("planned"),
                "trials": store.frame("trials"), "samples": store.frame("samples")}


def _datasets(runs: pd.DataFrame) -> dict[str, str]:
    """manifest hash -> data folder, over every run of a store."""
    found = {}
    for config in runs.config:
        parsed = json.loads(config)
        if parsed.get("manifest_hash"):
            found[parsed["manifest_hash"]] = parsed.get("data_dir", "?")
    return found


def _same_dataset(a: Path, runs_a: pd.DataFrame, b: Path, runs_b: pd.DataFrame) -> None:
    data_a, data_b = _datasets(runs_a), _datasets(runs_b)
    if data_a and data_b and not set(data_a) & set(data_b):
        name = lambda d: ", ".join(f"{h[:12]} ({folder})" for h, folder in d.items())  # noqa: E731
        raise GraspBenchError(f"{a} and {b} were swept on different datasets (manifest {name(data_a)} "
                              f"against {name(data_b)}); compare stores of one dataset")


def _machines(runs: pd.DataFrame) -> list[dict]:
    """The numerics record of each run (`bench.core.numerics.numerics_record`), {} for runs made
    before the record existed."""
    return [json.loads(c).get("numerics", {}) for c in runs.sort_values("run_id").config]


_MACHINE_FIELDS = ("cpu", "cpu_capability", "mkl_branch", "blas", "mkl", "torch", "torch_git", "mode")


def _machine_set(machines: list[dict]) -> set[tuple]:
    return {tuple(m.get(f) for f in _MACHINE_FIELDS) for m in machines}


def _describe_machine(m: dict) -> str:
    if not m:
        return "not recorded"
    return (f"{m.get('cpu')}, ATen {m.get('cpu_capability')}, {m.get('blas')} {m.get('mkl') or ''} "
            f"branch {m.get('mkl_branch')}, torch {m.get('torch')}, numerics {m.get('mode')}").replace("  ", " ")


def _machines_line(c: StoreComparison) -> str:
    describe = lambda ms: "; ".join(sorted({_describe_machine(m) for m in ms})) or "none"  # noqa: E731
    if not c.machines_differ:
        return f"machines: the same ({describe(c.machines_a)})"
    return f"machines differ: A {describe(c.machines_a)} | B {describe(c.machines_b)}"


def _trials_by_job(trials: pd.DataFrame, keys: set[str]) -> dict[str, pd.DataFrame]:
    trials = trials[trials.job_key.isin(keys)]
    return {k: g.sort_values("grasp") for k, g in trials.groupby("job_key")}


def _emd_by_job(samples: pd.DataFrame) -> dict[str, float | None]:
    return {k: (None if pd.isna(v) else float(v)) for k, v in zip(samples.job_key, samples.emd)}


def _job_difference(key: str, job: dict, ta: pd.DataFrame | None, tb: pd.DataFrame | None,
                    emd_a: float | None, emd_b: float | None) -> JobDifference:
    """How the trials of one job differ between the stores (grasp by grasp)."""
    ta = ta if ta is not None else pd.DataFrame(columns=["grasp", "success", "reason", "pose"])
    tb = tb if tb is not None else pd.DataFrame(columns=["grasp", "success", "reason", "pose"])
    merged = ta.merge(tb, on="grasp", how="outer", suffixes=("_a", "_b"))
    both = merged.dropna(subset=["success_a", "success_b"])
    unmatched = len(merged) - len(both)
    verdicts = int((both.success_a != both.success_b).sum()) + unmatched
    reasons = int((both.reason_a != both.reason_b).sum()) + unmatched
    deltas = [float(np.max(np.abs(pa - pb))) if np.isfinite(pa).all() and np.isfinite(pb).all()
              else (0.0 if np.array_equal(pa, pb, equal_nan=True) else float("inf"))
              for pa, pb in zip(both.pose_a, both.pose_b)]
    poses = sum(1 for pa, pb in zip(both.pose_a, both.pose_b) if pa.tobytes() != pb.tobytes()) + unmatched
    return JobDifference(
        key=key, job=job, sr_a=float(ta.success.mean()) if len(ta) else 0.0,
        sr_b=float(tb.success.mean()) if len(tb) else 0.0, verdicts=verdicts, reasons=reasons, poses=poses,
        pose_delta=max(deltas, default=0.0), emd_a=emd_a, emd_b=emd_b, grasps_a=len(ta), grasps_b=len(tb))


def _differs(d: JobDifference) -> bool:
    same_emd = d.emd_a == d.emd_b or (d.emd_a is not None and d.emd_b is not None and
                                      np.float64(d.emd_a).tobytes() == np.float64(d.emd_b).tobytes())
    return bool(d.verdicts or d.reasons or d.poses or not same_emd)


def _listed(title: str, jobs: pd.DataFrame) -> list[str]:
    if jobs.empty:
        return [f"{title}: 0"]
    names = [f"{r.method} T={r.T} {r.split}/{r.object} seed={r.seed}" for r in jobs.head(_LISTED).itertuples()]
    more = f" ... and {len(jobs) - _LISTED} more" if len(jobs) > _LISTED else ""
    return [f"{title}: {len(jobs)} ({'; '.join(names)}{more})"]


def _largest_lines(differing: list[JobDifference]) -> list[str]:
    sr = max(differing, key=lambda d: abs(d.sr_delta))
    pose = max(differing, key=lambda d: d.pose_delta)
    lines = [f"largest SR difference: {100 * sr.sr_delta:+.1f} points ({100 * sr.sr_a:.1f} -> "
             f"{100 * sr.sr_b:.1f} %), {sr.label()}",
             f"largest pose difference: {pose.pose_delta:.3g}, {pose.label()}"]
    with_emd = [d for d in differing if np.isfinite(d.emd_delta) and d.emd_delta != 0]
    if with_emd:
        emd = max(with_emd, key=lambda d: abs(d.emd_delta))
        lines.append(f"largest EMD difference: {emd.emd_delta:+.3g} ({emd.emd_a:.4g} -> {emd.emd_b:.4g}), "
                     f"{emd.label()}")
    return lines


def _cell_lines(cells: pd.DataFrame | None) -> list[str]:
    """SR of both stores per (method, T, split) where verdicts flipped."""
    if cells is None:
        return []
    moved = cells[cells.flips > 0]
    return [f"  {r.method} T={r.T} {r.split}: SR {100 * r.sr_a:.1f} -> {100 * r.sr_b:.1f} % "
            f"({r.flips} of {r.trials} verdicts flipped)" for r in moved.itertuples()]
