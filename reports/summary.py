"""Aggregation of a results store: per-object rows, then mean ± std across objects.

The paper's convention: success rate (SR) per object over its sampled grasps (averaged over
seeds), then mean ± std across the objects of a split.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from grasp_bench.bench.core.observation import OBSERVATIONS
from grasp_bench.bench.runner.store import ResultsStore, StoreUpgradeNeeded
from grasp_bench.bench.core.success import summarize_success

__all__ = ["method_info", "store_method_info", "is_variant", "is_main_row", "reference_methods", "load_frames",
           "current_keys", "per_object", "per_budget", "orientations", "select_observation", "summary_table"]

_KEYS = ["method", "T", "split"]
# What qualifies a latency figure (store format 2): the torch threads it was timed with, and the
# other processes' load (cores) and busy flag while it was. The worst of them is kept.
_LATENCY_QUALIFIERS = ["torch_threads", "other_load", "latency_busy"]
_QUALIFIER_AGG = {c: (c, "max") for c in _LATENCY_QUALIFIERS}


def method_info(run_config: dict) -> dict[str, dict]:
    """Per method, what its sampler class declared when the sweep ran (`report_info`):
    `native_T`, `is_reference`, `ignores_budget`, `report_budgets`, `variant_of`. Stores
    written before the sweep recorded it give the native budgets only."""
    info = {m: dict(i) for m, i in run_config.get("method_info", {}).items()}
    for m, T in run_config.get("native_T", {}).items():
        info.setdefault(m, {"native_T": T})
    return info


def store_method_info(runs: pd.DataFrame) -> dict[str, dict]:
    """`method_info` over every run of a store, oldest first, so that each method keeps what
    the latest run that swept it recorded: a store filled by several sweeps of different
    methods (e.g. the methods, then their ablations) knows all of them."""
    info: dict[str, dict] = {}
    for config in runs.sort_values("run_id").config if len(runs) else []:
        info.update(method_info(json.loads(config)))
    return info


def is_variant(info: dict[str, dict], method: str) -> bool:
    """Whether `method` was recorded as a variant of another method (`variant_of`)."""
    return bool(info.get(method, {}).get("variant_of"))


def is_main_row(info: dict[str, dict], method: str) -> bool:
    """Whether `method` belongs in the main table and the plots: a method, or a variant recorded
    with `main_row` (another public sampler of a method's weights). Stores swept before the key
    existed leave every variant to the variants' table."""
    return not is_variant(info, method) or bool(info[method].get("main_row"))


def orientations(runs: pd.DataFrame, planned: pd.DataFrame) -> list[str]:
    """The `--orientation` modes of the runs that planned the current jobs (sorted; one when the
    store is not mixed). A run recorded before the option existed presented objects canonically."""
    if planned.empty or runs.empty:
        return []
    configs = runs.set_index("run_id").config
    used = {json.loads(configs[r]).get("orientation", "canonical") for r in set(planned.run_id) if r in configs}
    return sorted(used)


def reference_methods(info: dict[str, dict]) -> set[str]:
    """The methods declared `is_reference` (the bounds every table is read against)."""
    return {m for m, i in info.items() if i.get("is_reference")}


def current_keys(planned: pd.DataFrame) -> set[str]:
    """The job key each (method, T, split, object, seed) was last planned with.

    A sweep with another checkpoint or simulator setting plans new keys for the same tuples;
    the older results stay in the store but are superseded, never averaged in.
    """
    if planned.empty:
        return set()
    view = planned["view"] if "view" in planned else pd.Series(np.nan, index=planned.index)
    latest = (planned.assign(view=view).sort_values("run_id")
              .groupby([*_KEYS, "object", "seed", "view"], dropna=False).tail(1))
    return set(latest.job_key)


def select_observation(frames: dict[str, pd.DataFrame], observation: str) -> dict[str, pd.DataFrame]:
    """`frames` with `trials`, `samples`, `jobs` and `planned` kept to one observation mode:
    "full" (rows whose `view` is NULL) or "partial" (single-view jobs, `bench.core.observation`)."""
    if observation not in OBSERVATIONS:
        raise ValueError(f"observation must be one of {OBSERVATIONS}, got {observation!r}")
    out = dict(frames)
    for t in ("trials", "samples", "jobs", "planned"):
        frame = frames[t]
        full = frame["view"].isna() if "view" in frame else pd.Series(True, index=frame.index)
        out[t] = frame[full if observation == "full" else ~full].reset_index(drop=True)
    return out


def load_frames(store_path: str | Path, current_only: bool = True) -> dict[str, pd.DataFrame]:
    """The store's tables: `trials`, `samples`, `jobs`, `planned`, `runs`.

    With `current_only`, `trials`, `samples` and `jobs` keep only the current job keys. The
    store is opened read-only (so a store on read-only media can be read, and nothing else is
    made a store); one of an older format is opened writable once, to be upgraded.
    """
    try:
        opened = ResultsStore(store_path, readonly=True)
    except StoreUpgradeNeeded:
        opened = ResultsStore(store_path)
    with opened as store:
        frames = {t: store.frame(t) for t in ("trials", "samples", "jobs", "planned", "runs")}
    if current_only:
        keys = current_keys(frames["planned"])
        for t in ("trials", "samples", "jobs"):
            frames[t] = frames[t][frames[t].job_key.isin(keys)].reset_index(drop=True)
        frames["planned"] = frames["planned"][frames["planned"].job_key.isin(keys)].reset_index(drop=True)
    return frames


def per_object(trials: pd.DataFrame, samples: pd.DataFrame) -> pd.DataFrame:
    """One row per (method, T, split, object): SR, collision rate, EMD, latency, NFE over seeds."""
    if trials.empty:
        return pd.DataFrame(columns=[*_KEYS, "object", "seeds", "grasps", "success_rate",
                                     "collision_rate", "emd", "emd_floor", "latency_ms", "latency_iqr_ms",
                                     "nfe", *_LATENCY_QUALIFIERS])
    t = trials.assign(collision=trials.reason.eq("collision_at_start"))
    by_job = t.groupby(["job_key", *_KEYS, "object", "seed"]).agg(
        grasps=("success", "size"), success_rate=("success", "mean"), collision_rate=("collision", "mean")
    )
    s = samples.set_index("job_key")[["emd", "emd_floor", "latency_ms", "latency_iqr_ms", "nfe",
                                      *_LATENCY_QUALIFIERS]]
    joined = by_job.reset_index().join(s, on="job_key", how="left")
    return (
        joined.groupby([*_KEYS, "object"])
        .agg(seeds=("seed", "nunique"), grasps=("grasps", "sum"), success_rate=("success_rate", "mean"),
             collision_rate=("collision_rate", "mean"), emd=("emd", "mean"), emd_floor=("emd_floor", "mean"),
             latency_ms=("latency_ms", "median"), latency_iqr_ms=("latency_iqr_ms", "median"),
             nfe=("nfe", "max"), **_QUALIFIER_AGG)
        .reset_index()
    )  # fmt: skip


def per_budget(objects: pd.DataFrame) -> pd.DataFrame:
    """One row per (method, T, split): SR and EMD mean ± std across objects, the SR's percentile
    bootstrap 95% interval over objects (`sr_ci_low`, `sr_ci_high`), latency, NFE, and `seeds`,
    the fewest seeds any of its objects has a result for."""
    if objects.empty:
        return pd.DataFrame(columns=[*_KEYS, "objects", "seeds", "sr_mean", "sr_std", "sr_ci_low", "sr_ci_high",
                                     "emd_mean", "emd_std", "emd_floor", "latency_ms", "latency_iqr_ms", "nfe",
                                     "collision_rate", *_LATENCY_QUALIFIERS])
    grouped = objects.groupby(_KEYS)
    summaries = grouped.success_rate.apply(lambda sr: summarize_success(sr.to_numpy()))
    table = grouped.agg(
        objects=("object", "nunique"),
        seeds=("seeds", "min"),  # every object has results for at least this many seeds
        sr_mean=("success_rate", "mean"),
        sr_std=("success_rate", lambda x: float(np.std(x))),
        emd_mean=("emd", "mean"),
        emd_std=("emd", lambda x: float(np.nanstd(x)) if x.notna().any() else np.nan),
        emd_floor=("emd_floor", "mean"),
        latency_ms=("latency_ms", "median"),
        latency_iqr_ms=("latency_iqr_ms", "median"),  # spread over the timed repeats
        nfe=("nfe", "max"),
        collision_rate=("collision_rate", "mean"),
        **_QUALIFIER_AGG,
    )
    table.insert(table.columns.get_loc("sr_std") + 1, "sr_ci_low", [s.ci_low for s in summaries[table.index]])
    table.insert(table.columns.get_loc("sr_ci_low") + 1, "sr_ci_high", [s.ci_high for s in summaries[table.index]])
    return table.reset_index()


def summary_table(store_path: str | Path) -> str:
    """The one-screen table printed at the end of a sweep (full-cloud jobs, then single-view
    jobs under a heading of their own when the store has any)."""
    frames = load_frames(store_path)
    parts = []
    for observation in OBSERVATIONS:
        chosen = select_observation(frames, observation)
        budgets = per_budget(per_object(chosen["trials"], chosen["samples"]))
        if not budgets.empty:
            heading = [] if observation == "full" else ["partial observation (single-view clouds; "
                                                        "SR per object over its views and seeds):"]
            parts.append("\n".join([*heading, _summary_lines(budgets)]))
    return "\n\n".join(parts) if parts else "(no finished jobs)"


def _summary_lines(budgets: pd.DataFrame) -> str:
    view = pd.DataFrame({
        "method": budgets.method, "T": budgets["T"], "split": budgets.split, "objects": budgets.objects,
        "SR %": [f"{100 * m:.1f} ± {100 * s:.1f}" for m, s in zip(budgets.sr_mean, budgets.sr_std)],
        "EMD": [f"{m:.3f} ± {s:.3f}" if pd.notna(m) else "-" for m, s in zip(budgets.emd_mean, budgets.emd_std)],
        "latency ms": [f"{v:.1f}" if pd.notna(v) else "-" for v in budgets.latency_ms],
        "NFE": budgets.nfe.astype("Int64"),
    })  # fmt: skip
    return view.to_string(index=False)
