"""What the cloud filter changes: each filtered row beside the raw row it filters.

A filtered row `METHOD+FILTER` (`sweep --filter`) is the same sampler at the same T, split and
objects as the raw row `METHOD`, drawing K times as many grasps and simulating the first N its
filter keeps. This table puts the two side by side, so that what the filter is worth can be read
in one line: the success rate with and without it, how the failures it targets shrink (the open
hand colliding at the start, nothing between the fingers), what the shortfall costs (grasps the
survivors could not fill, `filtered_out`) and what the extra draws and the filter cost in time.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from grasp_bench.bench.runner.filtering import FILTERED_OUT, split_row
from grasp_bench.sim.verdict import Reason

__all__ = ["filter_effect_table"]

COLLISION, EMPTY = Reason.COLLISION_AT_START.value, Reason.NOTHING_BETWEEN_FINGERS.value

_COLUMNS = ["method", "filter", "T", "split", "SR raw %", "SR filtered %", "gain (points)", "filled %",
            "collision at start, raw %", "collision at start, filtered %", "collision + empty, raw %",
            "collision + empty, filtered %", "filtered out %", "latency raw (ms)", "latency filtered (ms)",
            "latency ratio"]


def _failure_shares(trials: pd.DataFrame) -> pd.DataFrame:
    """Per (method, T, split): the share of its failed trials (%) of each failure reason the
    filter targets, and of the shortfall; NaN where a row has no failure."""
    failed = trials[~trials.success.astype(bool)]
    counts = failed.groupby(["method", "T", "split"]).reason.value_counts().unstack("reason", fill_value=0)
    for reason in (COLLISION, EMPTY, FILTERED_OUT):
        if reason not in counts:
            counts[reason] = 0
    total = counts.sum(axis=1).replace(0, np.nan)
    return pd.DataFrame({"collision": 100 * counts[COLLISION] / total,
                         "both": 100 * (counts[COLLISION] + counts[EMPTY]) / total,
                         "short": 100 * counts[FILTERED_OUT] / total})


def filter_effect_table(budgets: pd.DataFrame, trials: pd.DataFrame) -> pd.DataFrame:
    """One line per filtered row (method, filter, T, split) whose raw row was swept too.

    Args:
        budgets: `summary.per_budget` rows (SR mean across objects, median latency), raw and
            filtered rows of one observation.
        trials: the trials behind them (`success`, `reason`), for the failure shares.

    Returns:
        `SR raw %` / `SR filtered %` and their difference in points; `filled %`, the share of
        the filtered row's trials its survivors filled; each failure share in % of that row's
        failed trials (the collision at start, it plus nothing between the fingers, and, for
        the filtered row, `filtered out`, the grasps no survivor filled); both rows' median
        latency and their ratio (the filtered call draws K N grasps and filters them). Empty
        when no filtered row has its raw row beside it.
    """
    if budgets.empty or trials.empty:
        return pd.DataFrame(columns=_COLUMNS)
    shares = _failure_shares(trials).reindex(budgets.set_index(["method", "T", "split"]).index)  # NaN: no failure
    filled = 100 * trials.groupby(["method", "T", "split"]).reason.apply(lambda r: float((r != FILTERED_OUT).mean()))
    rows = budgets.set_index(["method", "T", "split"])
    records = []
    for (row, T, split), filtered in rows.iterrows():
        method, name = split_row(row)
        if name is None or (method, T, split) not in rows.index:
            continue
        raw = rows.loc[(method, T, split)]
        mine, theirs = shares.loc[(row, T, split)], shares.loc[(method, T, split)]
        records.append({
            "method": method, "filter": name, "T": int(T), "split": split,
            "SR raw %": 100 * raw.sr_mean, "SR filtered %": 100 * filtered.sr_mean,
            "gain (points)": 100 * (filtered.sr_mean - raw.sr_mean), "filled %": filled.loc[(row, T, split)],
            "collision at start, raw %": theirs.collision, "collision at start, filtered %": mine.collision,
            "collision + empty, raw %": theirs.both,
            "collision + empty, filtered %": mine.both, "filtered out %": mine.short,
            "latency raw (ms)": raw.latency_ms, "latency filtered (ms)": filtered.latency_ms,
            "latency ratio": filtered.latency_ms / raw.latency_ms if raw.latency_ms else np.nan,
        })  # fmt: skip
    if not records:
        return pd.DataFrame(columns=_COLUMNS)
    table = pd.DataFrame(records, columns=_COLUMNS).sort_values(["method", "filter", "T", "split"])
    return table.round({c: 1 for c in _COLUMNS[4:13]} | {c: 2 for c in _COLUMNS[13:]}).reset_index(drop=True)
