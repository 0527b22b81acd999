"""What the cloud filter changes: each filtered row beside the raw row it filters.

A filtered row `METHOD+FILTER` (`sweep --filter`) is the same sampler at the same T, split and
objects as the raw row `METHOD`, drawing K times as many grasps and simulating the first N its
filter keeps. This table puts the two side by side, so that what the filter is worth can be read
in one line: the success rate with and without it, the failures it targets (the open hand
colliding at the start, in % of all grasps and of the failures; nothing between the fingers),
what the shortfall costs (grasps the survivors could not fill, `filtered_out`) and what the
extra draws and the filter cost in time. A share of the failures can grow while the failures
it counts fall (the filter removes others too), so the collision is also given per grasp.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from grasp_bench.bench.runner.filtering import FILTERED_OUT, split_row
from grasp_bench.sim.verdict import Reason

__all__ = ["filter_effect_table"]

COLLISION, EMPTY = Reason.COLLISION_AT_START.value, Reason.NOTHING_BETWEEN_FINGERS.value

_COLUMNS = ["method", "filter", "T", "split", "objects", "jobs", "SR raw %", "SR filtered %", "gain (points)",
            "filled %", "collision at start, raw % of grasps", "collision at start, filtered % of grasps",
            "collision at start, raw % of failures", "collision at start, filtered % of failures",
            "collision + empty, raw % of failures", "collision + empty, filtered % of failures",
            "filtered out % of failures", "latency raw (ms)", "latency filtered (ms)", "latency ratio"]
_PERCENT = _COLUMNS[6:17]
_KEYS = ["method", "T", "split"]


def _percent(part: int, whole: int) -> float:
    return 100 * part / whole if whole else np.nan


def _sr(trials: pd.DataFrame) -> float:
    """Mean across objects of each object's success rate over its jobs (`per_object`, `per_budget`)."""
    return float(trials.groupby("object").success.mean().mean())


def _compare(raw: pd.DataFrame, filtered: pd.DataFrame) -> dict[str, float]:
    """The SR and failure columns of one line, from the two rows' trials on the same jobs."""
    line: dict[str, float] = {"SR raw %": 100 * _sr(raw), "SR filtered %": 100 * _sr(filtered)}
    line["gain (points)"] = line["SR filtered %"] - line["SR raw %"]
    line["filled %"] = 100 * float((filtered.reason != FILTERED_OUT).mean())
    for label, rows in (("raw", raw), ("filtered", filtered)):
        failed = rows.reason[~rows.success]
        collision, empty = int((failed == COLLISION).sum()), int((failed == EMPTY).sum())
        line[f"collision at start, {label} % of grasps"] = _percent(collision, len(rows))
        line[f"collision at start, {label} % of failures"] = _percent(collision, len(failed))
        line[f"collision + empty, {label} % of failures"] = _percent(collision + empty, len(failed))
    failed = filtered.reason[~filtered.success]
    line["filtered out % of failures"] = _percent(int((failed == FILTERED_OUT).sum()), len(failed))
    return line


def filter_effect_table(budgets: pd.DataFrame, trials: pd.DataFrame) -> pd.DataFrame:
    """One line per filtered row (method, filter, T, split) whose raw row was swept too, both
    read on the jobs (object, seed) they share, so a filtered sweep of a few objects is never
    set beside a raw sweep of many.

    Args:
        budgets: `summary.per_budget` rows of one observation, raw and filtered (their latency).
        trials: the trials behind them (`object`, `seed`, `success`, `reason`).

    Returns:
        `objects`, `jobs`: what both rows share; `SR raw %` / `SR filtered %` (mean across those
        objects) and their difference in points; `filled %`, the share of the filtered row's
        trials its survivors filled; the collision at start in % of all grasps (what the filter
        removes) and in % of each row's failures, that plus nothing between the fingers in % of
        failures, and `filtered out` (grasps no survivor filled) in % of the filtered row's
        failures; both rows' median latency and their ratio (the filtered call draws K N grasps
        and filters them). Empty when no filtered row has its raw row beside it.
    """
    if budgets.empty or trials.empty:
        return pd.DataFrame(columns=_COLUMNS)
    trials = trials.assign(success=trials.success.astype(bool))
    latency = budgets.set_index(_KEYS).latency_ms
    by_row = dict(iter(trials.groupby(_KEYS)))
    records = []
    for (row, T, split), filtered in by_row.items():
        method, name = split_row(row)
        raw = by_row.get((method, T, split))
        if name is None or raw is None:
            continue
        shared = pd.MultiIndex.from_frame(raw[["object", "seed"]]).intersection(
            pd.MultiIndex.from_frame(filtered[["object", "seed"]]))
        if shared.empty:
            continue
        raw, filtered = (t[pd.MultiIndex.from_frame(t[["object", "seed"]]).isin(shared)] for t in (raw, filtered))
        raw_ms, filtered_ms = latency.get((method, T, split), np.nan), latency.get((row, T, split), np.nan)
        records.append({
            "method": method, "filter": name, "T": int(T), "split": split,
            "objects": shared.get_level_values(0).nunique(), "jobs": len(shared), **_compare(raw, filtered),
            "latency raw (ms)": raw_ms, "latency filtered (ms)": filtered_ms,
            "latency ratio": filtered_ms / raw_ms if raw_ms > 0 else np.nan,
        })  # fmt: skip
    if not records:
        return pd.DataFrame(columns=_COLUMNS)
    table = pd.DataFrame(records, columns=_COLUMNS).sort_values(["method", "filter", "T", "split"])
    return table.round({c: 1 for c in _PERCENT} | {c: 2 for c in _COLUMNS[17:]}).reset_index(drop=True)
