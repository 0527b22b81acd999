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


def completeness_notes(missing: pd.DataFrame, failed: pd.DataFrame) -> list[str]:
    """One line per kind of gap, then one indented line per (method, T, split)."""
    notes: list[str] = []
    for frame, headline, what in (
        (missing, "planned job(s) have no result yet (sweep running or interrupted)", "missing"),
        (failed, "job(s) failed (messages in failures.csv; a rerun of the sweep retries them)", "failed"),
    ):
        if len(frame):
            notes.append(f"{len(frame)} {headline}:")
            by = frame.groupby(_KEYS).size().reset_index(name="jobs")
            notes += [f"  {r.method} T={r.T} {r.split}: {r.jobs} {what}" for r in by.itertuples()]
    return notes


def mark_partial_rows(main: pd.DataFrame, budgets: pd.DataFrame, planned: pd.DataFrame) -> pd.DataFrame:
    """`main` with "[k/n objects]" after each SR and EMD cell averaged over k < n planned objects.

    Args:
        main: `tables.main_table` output (columns "SR ID (%)", "EMD ID", ... per split).
        budgets: `summary.per_budget` rows (their `objects` column counts objects with results).
        planned: the current `planned` rows.
    """
    if main.empty or planned.empty:
        return main
    wanted = planned.groupby(_KEYS).object.nunique()
    have = budgets.set_index(_KEYS).objects if not budgets.empty else pd.Series(dtype=int)
    marked = main.copy()
    for i, row in main.iterrows():
        for split in ("id", "ood"):
            key = (row["method"], row["T"], split)
            n, k = wanted.get(key, 0), int(have.get(key, 0))
            if 0 < k < n:
                for column in (f"SR {split.upper()} (%)", f"EMD {split.upper()}"):
                    if column in marked.columns:
                        marked.at[i, column] = f"{row[column]} [{k}/{n} objects]"
    return marked
