"""The paper's tables from per-budget rows: main (SR/EMD per split), variants, latency, failures."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from grasp_bench.reports.summary import is_main_row, reference_methods

__all__ = ["main_table", "variants_table", "table_splits", "latency_table", "write_table", "failure_table",
           "filter_table"]


def _pm(mean: float, std: float, scale: float = 1.0, digits: int = 1) -> str:
    if pd.isna(mean):
        return "-"
    return f"{scale * mean:.{digits}f} ± {scale * std:.{digits}f}"


def _interval(row: pd.Series, scale: float = 1.0, digits: int = 1) -> str:
    """"[low, high]" of a per-budget row's SR bootstrap interval, "-" where it has none."""
    low, high = row.get("sr_ci_low", np.nan), row.get("sr_ci_high", np.nan)
    if pd.isna(low) or pd.isna(high):
        return "-"
    return f"[{scale * low:.{digits}f}, {scale * high:.{digits}f}]"


_FIRST_SPLITS = ("id", "ood")  # always columns of the main table, in this order


def table_splits(budgets: pd.DataFrame) -> list[str]:
    """The splits a table shows: `id` and `ood` always, then any other split the rows have
    (`real`, `train`, ...) in alphabetical order."""
    others = sorted(set(budgets.split) - set(_FIRST_SPLITS)) if len(budgets) else []
    return [*_FIRST_SPLITS, *others]


def _rows_of(method: str, budgets: pd.DataFrame, info: dict[str, dict]) -> list[tuple[str, int]]:
    """(method, T) at its native T and the `report_budgets` it declares, where the rows have them."""
    declared = info.get(method, {})
    Ts = {declared.get("native_T", int(budgets[budgets.method == method]["T"].min()))}
    Ts |= set(declared.get("report_budgets", ()))
    return [(method, T) for T in sorted(Ts) if ((budgets.method == method) & (budgets["T"] == T)).any()]


def _main_rows(budgets: pd.DataFrame, info: dict[str, dict]) -> list[tuple[str, int]]:
    rows = []
    bounds = reference_methods(info)
    for method in sorted(budgets.method.unique(), key=lambda m: (m in bounds, m)):
        if is_main_row(info, method):
            rows += _rows_of(method, budgets, info)
    return rows


def _records(rows: list[tuple[str, int]], budgets: pd.DataFrame) -> pd.DataFrame:
    """One record per (method, T): SR (mean ± std, 95% interval) and EMD for each split."""
    splits = table_splits(budgets)
    records = []
    for method, T in rows:
        rec: dict[str, object] = {"method": method, "T": T}
        mine = budgets[(budgets.method == method) & (budgets["T"] == T)]
        if "seeds" in mine:  # how many seeds each SR averages (a store can be filled seed by seed)
            rec["seeds"] = int(mine.seeds.min()) if mine.seeds.notna().any() else "-"
        for split in splits:
            row = mine[mine.split == split]
            r = row.iloc[0] if len(row) else None
            rec[f"SR {split.upper()} (%)"] = _pm(r.sr_mean, r.sr_std, 100) if r is not None else "-"
            rec[f"SR {split.upper()} 95% CI"] = _interval(r, 100) if r is not None else "-"
            rec[f"EMD {split.upper()}"] = _pm(r.emd_mean, r.emd_std, digits=4) if r is not None else "-"
        records.append(rec)
    return pd.DataFrame(records)


def main_table(budgets: pd.DataFrame, info: dict[str, dict]) -> pd.DataFrame:
    """Each method at its native T and the `report_budgets` it declares (GraspMF: T = 1 and 5):
    SR % (mean ± std across objects, and its percentile bootstrap 95% interval over objects)
    and EMD, for `id`, `ood` and any other split swept (`table_splits`).

    Args:
        info: `summary.method_info` of the run. Reference samplers (`is_reference`: oracle,
            prior) come last, as the bounds the other rows sit between. Variants
            (`variant_of` set) are left to `variants_table`, except those recorded with
            `main_row` (`se3dif-fit` beside `se3dif`).
    """
    return _records(_main_rows(budgets, info), budgets)


def variants_table(budgets: pd.DataFrame, info: dict[str, dict]) -> pd.DataFrame:
    """The swept variants (ablations such as `graspmf-gs`, sampling variants such as
    `bridger-flat`) grouped by the method they are variants of, each group led by that method's
    own rows when it was swept too, each at the budgets the main table would show it: the
    columns of `main_table`. Variants recorded with `main_row` are the main table's. Empty
    when no such variant was swept."""
    methods = set(budgets.method)
    family: dict[str, list[str]] = {}
    for method in sorted(methods):
        if not is_main_row(info, method):  # a variant the main table does not show
            family.setdefault(info[method]["variant_of"], []).append(method)
    rows = [r for parent in sorted(family) for m in [parent, *family[parent]] if m in methods
            for r in _rows_of(m, budgets, info)]  # fmt: skip
    return _records(rows, budgets)


def latency_table(budgets: pd.DataFrame) -> pd.DataFrame:
    """Per method and T: NFE per step, NFE total, latency median and spread (IQR of the repeats),
    the torch threads it was timed with, and `busy` (yes: other processes loaded the machine
    while it was timed, so the figure may be inflated; - : not recorded, a store before format 2)."""
    columns = ["method", "T", "NFE/step", "NFE", "latency_ms", "latency_iqr_ms", "threads", "busy"]
    if budgets.empty:
        return pd.DataFrame(columns=columns)
    grouped = budgets.groupby(["method", "T"], as_index=False).agg(
        NFE=("nfe", "max"), latency_ms=("latency_ms", "median"), latency_iqr_ms=("latency_iqr_ms", "median"),
        threads=("torch_threads", "max"), busy=("latency_busy", "max"),
    )
    grouped.insert(2, "NFE/step", grouped.NFE / grouped["T"])
    grouped["threads"] = grouped.threads.astype("Int64")
    grouped["busy"] = [("yes" if b else "no") if pd.notna(b) else "-" for b in grouped.busy]
    return grouped[columns].round({"latency_ms": 2, "latency_iqr_ms": 2, "NFE/step": 2})


def failure_table(trials: pd.DataFrame) -> pd.DataFrame:
    """Histogram of verdict reasons per (method, T, split), as fractions of the trials."""
    if trials.empty:
        return pd.DataFrame(columns=["method", "T", "split", "trials"])
    counts = trials.groupby(["method", "T", "split", "reason"]).size().unstack("reason", fill_value=0)
    fractions = counts.div(counts.sum(axis=1), axis=0).round(4)
    fractions.insert(0, "trials", counts.sum(axis=1))
    return fractions.reset_index()


def filter_table(trials: pd.DataFrame, samples: pd.DataFrame) -> pd.DataFrame:
    """Per row swept through a cloud filter (`--filter`; method `METHOD+FILTER`), T, split and
    observation: K, jobs, `passed %` (of the K N grasps drawn, the share the filter kept),
    `filled %` (of the N grasps per job, the share its survivors filled; the rest are
    `filtered_out` failures) and `short jobs` (fewer than N survivors). Empty without such jobs."""
    columns = ["method", "T", "split", "observation", "K", "jobs", "passed %", "filled %", "short jobs"]
    if "oversample" not in samples or samples.oversample.isna().all() or trials.empty:
        return pd.DataFrame(columns=columns)
    s = samples[samples.oversample.notna()]
    s = s.assign(N=s.job_key.map(trials.groupby("job_key").size())).dropna(subset=["N"])
    s = s.assign(passed=s.survivors / (s.oversample * s.N), filled=np.minimum(s.survivors, s.N) / s.N,
                 short=s.survivors < s.N, observation=np.where(s["view"].isna(), "full", "partial"))
    table = s.groupby(["method", "T", "split", "observation"], as_index=False).agg(
        K=("oversample", "max"), jobs=("job_key", "size"), passed=("passed", "mean"), filled=("filled", "mean"),
        short=("short", "sum"))
    table["K"], table["short"] = table.K.astype(int), table.short.astype(int)
    table["passed"], table["filled"] = (100 * table.passed).round(1), (100 * table.filled).round(1)
    return table.set_axis(columns, axis=1)


def write_table(df: pd.DataFrame, stem: Path, formats: tuple[str, ...] = ("md", "csv", "tex")) -> list[Path]:
    """Write `df` as stem.md / stem.csv / stem.tex; returns the paths."""
    paths = []
    for fmt in formats:
        path = stem.with_suffix(f".{fmt}")
        if fmt == "md":
            path.write_text(df.to_markdown(index=False) + "\n")
        elif fmt == "csv":
            df.to_csv(path, index=False)
        elif fmt == "tex":
            path.write_text(df.replace({np.nan: "-"}).to_latex(index=False, escape=True))
        paths.append(path)
    return paths
