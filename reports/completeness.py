"""What a report covers: jobs without a result, failed jobs, and rows over fewer objects than planned.

A partial store is a normal state (a sweep still running, interrupted, or with failed jobs);
these helpers keep the report honest about it: failed jobs are called failed, jobs not run yet
are called missing, and a main-table cell averaged over fewer objects than planned says so.
"""

from __future__ import annotations

import pandas as pd

__all__ = ["completeness_notes", "failed_jobs", "mark_partial_rows", "missing_jobs"]

_KEYS = ["method", "T", "split"]


def missing_jobs(planned: pd.DataFrame, jobs: pd.DataFrame) -> pd.DataFrame:
    """Planned jobs with no result at all (neither done nor failed)."""
    return planned[~planned.job_key.isin(set(jobs.job_key))]


def failed_jobs(jobs: pd.DataFrame) -> pd.DataFrame:
    return jobs[jobs.status == "failed"]


_MAX_DETAIL_LINES = 30  # past this many (method, T, split) lines, one line per (method, split)


def _gap_lines(frame: pd.DataFrame, what: str) -> list[str]:
    """Indented lines per (method, T, split), or per (method, split) with its budgets when a
    long sweep has many gaps (a report over a half-finished grid stays readable)."""
    by = frame.groupby(_KEYS).size().reset_index(name="jobs")
    if len(by) <= _MAX_DETAIL_LINES:
        return [f"  {r.method} T={r.T} {r.split}: {r.jobs} {what}" for r in by.itertuples()]
    lines = []
    for (method, split), rows in by.groupby(["method", "split"]):
        budgets = ",".join(str(T) for T in sorted(rows["T"]))
        lines.append(f"  {method} {split}: {int(rows.jobs.sum())} {what} (T = {budgets})")
    return lines


def completeness_notes(missing: pd.DataFrame, failed: pd.DataFrame) -> list[str]:
    """One line per kind of gap, then indented lines saying where (`_gap_lines`)."""
    notes: list[str] = []
    for frame, headline, what in (
        (missing, "planned job(s) have no result yet (sweep running or interrupted)", "missing"),
        (failed, "job(s) failed (messages in failures.csv; a rerun of the sweep retries them)", "failed"),
    ):
        if len(frame):
            notes.append(f"{len(frame)} {headline}:")
            notes += _gap_lines(frame, what)
    return notes


def mark_partial_rows(main: pd.DataFrame, budgets: pd.DataFrame, planned: pd.DataFrame,
                      jobs: pd.DataFrame | None = None) -> pd.DataFrame:
    """`main` with "[k/n objects]" after each SR and EMD cell averaged over k < n planned objects,
    or, where every object has a result but some of its seeds (or views) do not, "[k/n jobs]".

    Args:
        main: `tables.main_table` output (columns "SR ID (%)", "EMD ID", ... per split).
        budgets: `summary.per_budget` rows (their `objects` column counts objects with results).
        planned: the current `planned` rows.
        jobs: the current `jobs` rows (done ones count); None: objects alone are checked.
    """
    if main.empty or planned.empty:
        return main
    wanted = planned.groupby(_KEYS).object.nunique()
    have = budgets.set_index(_KEYS).objects if not budgets.empty else pd.Series(dtype=int)
    wanted_jobs = planned.groupby(_KEYS).size()
    done = jobs[jobs.status == "done"] if jobs is not None else None
    have_jobs = done.groupby(_KEYS).size() if done is not None and len(done) else pd.Series(dtype=int)
    marked = main.copy()
    splits = [sp for sp in dict.fromkeys([*planned.split, *budgets.get("split", [])])
              if f"SR {sp.upper()} (%)" in main.columns]  # fmt: skip
    for i, row in main.iterrows():
        for split in splits:
            key = (row["method"], row["T"], split)
            n, k = wanted.get(key, 0), int(have.get(key, 0))
            mark = None
            if 0 < k < n:
                mark = f"[{k}/{n} objects]"
            elif done is not None and k > 0 and int(have_jobs.get(key, 0)) < wanted_jobs.get(key, 0):
                mark = f"[{int(have_jobs.get(key, 0))}/{wanted_jobs.get(key, 0)} jobs]"
            if mark is not None:
                for column in (f"SR {split.upper()} (%)", f"EMD {split.upper()}"):
                    if column in marked.columns:
                        marked.at[i, column] = f"{row[column]} {mark}"
    return marked
