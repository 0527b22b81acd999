"""Success rate against training compute: the series rows of a store (`sweep --series`).

A series row `NAME@STEP` holds the jobs of one checkpoint kept at STEP by one training run; the
sweep recorded, per row, its method, step, recipe digest and the core-seconds spent to that step
(`bench.runner.series.series_record`). This module turns them into

- `curve_table`: one row per (method, T, split, step): SR mean across objects with its
  percentile-bootstrap 95 % interval, and the core-hours;
- `trend_table`: per (method, T, split), the least-squares line SR = a + b log2(step), its gain
  per doubling b with its standard error, and the line carried to the GraspMF paper's step count,
  an extrapolation with a 95 % prediction interval;
- `fastest_table`: every method's SR interpolated at common core-hour budgets, ranked;
- `compute_plot`: SR against steps and against core-hours, log x, a row of panels per split and
  one line per method and T in each.

A curve runs through the checkpoints of one recipe: a store holding two recipes for one method
is refused (`GraspBenchError`), never drawn as one line.
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from scipy import stats  # noqa: E402

from grasp_bench.bench.core.atomic import atomic_path  # noqa: E402
from grasp_bench.bench.core.errors import GraspBenchError  # noqa: E402

__all__ = ["PAPER_STEPS", "is_series_row", "curve_table", "check_one_recipe", "native_lines", "trend_table", "fastest_table",
           "compute_plot"]

PAPER_STEPS = 1_870_000
"""The GraspMF paper's optimisation steps: ~10 K epochs of 2 objects per batch over 90 % of its
416 ACRONYM instances (374 objects, 187 batches an epoch)."""

_SPLIT_STYLE = {"id": "-", "ood": "--", "real": ":"}


def is_series_row(info: dict[str, dict], method: str) -> bool:
    """Whether `method` is a series row (`NAME@STEP`, recorded with `series_of`)."""
    return bool(info.get(method, {}).get("series_of"))


def curve_table(budgets: pd.DataFrame, info: dict[str, dict]) -> pd.DataFrame:
    """The series rows of `budgets` (`summary.per_budget` of series jobs) by method and step.

    Columns: method, T, split, step, core_hours, objects, seeds, sr, sr_low, sr_high (percent),
    recipe. Filtered series rows (`NAME@STEP+FILTER`) are left out: a curve is of raw draws.

    The recipe is the latest run's record of each row; `check_one_recipe` checks the jobs.
    """
    rows = []
    for r in budgets.itertuples(index=False):
        record = info.get(r.method, {})
        if not record.get("series_of") or record.get("filter"):
            continue
        core = record.get("core_seconds")
        rows.append({"method": record["series_of"], "T": int(r.T), "split": r.split, "step": int(record["step"]),
                     "core_hours": np.nan if core is None else core / 3600.0, "objects": int(r.objects),
                     "seeds": int(r.seeds), "sr": 100 * r.sr_mean, "sr_low": 100 * r.sr_ci_low,
                     "sr_high": 100 * r.sr_ci_high, "recipe": record.get("recipe") or "unrecorded"})
    columns = ["method", "T", "split", "step", "core_hours", "objects", "seeds", "sr", "sr_low", "sr_high", "recipe"]
    return pd.DataFrame(rows, columns=columns).sort_values(["method", "T", "split", "step"]).reset_index(drop=True)


def check_one_recipe(jobs: pd.DataFrame, runs: pd.DataFrame) -> None:
    """Refuse series jobs of one method computed from checkpoints of two training recipes.

    Each job's recipe is the one its own run recorded for its row (a later run of the same
    row name with other budgets leaves the earlier jobs in place, with their recipe).

    Args:
        jobs: the current series jobs (`method`, `run_id`); runs: the store's `runs` table.
    Raises:
        GraspBenchError: naming the method and both digests.
    """
    recorded = {int(r.run_id): json.loads(r.config).get("method_info", {}) for r in runs.itertuples()}
    recipes: dict[str, set[str]] = {}
    for row, run_id in zip(jobs.method, jobs.run_id):
        record = recorded.get(int(run_id), {}).get(row, {})
        if record.get("series_of"):
            recipes.setdefault(record["series_of"], set()).add(record.get("recipe") or "unrecorded")
    for method, found in sorted(recipes.items()):
        if len(found) > 1:
            raise GraspBenchError(
                f"the store holds {len(found)} training recipes for {method} ({', '.join(sorted(found))}): a curve "
                "runs through the checkpoints of one training run; sweep each run's --series into its own --out")


def trend_table(curve: pd.DataFrame, target_steps: int = PAPER_STEPS) -> pd.DataFrame:
    """Per (method, T, split): SR = a + b log2(step) by least squares over the steps after the
    line's last zero (a line still at 0 % has not begun to learn grasps: VSIGD spends the first
    30 % of its steps on shape inference alone), when three or more remain.

    Columns: points, first/last step, gain_per_doubling (b, points of SR) and its standard error,
    r2, fit_at_last (the line at the last step), target_steps, extrapolated (the line there) with
    its 95 % prediction interval (t with points - 2 degrees of freedom), all clipped to
    [0, 100] (`clipped` says where the line itself left that range).
    """
    rows = []
    for (method, T, split), g in curve.groupby(["method", "T", "split"]):
        g = g.sort_values("step")
        zeros = np.flatnonzero(g.sr.to_numpy(float) <= 0)
        g = g.iloc[zeros[-1] + 1:] if len(zeros) else g
        if g.step.nunique() < 3:
            continue
        x, y = np.log2(g.step.to_numpy(float)), g.sr.to_numpy(float)
        fit = stats.linregress(x, y)
        n = len(x)
        residual = np.sqrt(np.sum((y - (fit.intercept + fit.slope * x)) ** 2) / (n - 2))
        x0 = np.log2(target_steps)
        spread = residual * np.sqrt(1 + 1 / n + (x0 - x.mean()) ** 2 / np.sum((x - x.mean()) ** 2))
        centre = fit.intercept + fit.slope * x0
        half = stats.t.ppf(0.975, n - 2) * spread
        rows.append({"method": method, "T": T, "split": split, "points": n, "first_step": int(g.step.min()),
                     "last_step": int(g.step.max()), "gain_per_doubling": fit.slope, "gain_se": fit.stderr,
                     "r2": fit.rvalue**2,
                     "fit_at_last": fit.intercept + fit.slope * x.max(), "target_steps": target_steps,
                     "extrapolated": float(np.clip(centre, 0, 100)),
                     "extrapolated_low": float(np.clip(centre - half, 0, 100)),
                     "extrapolated_high": float(np.clip(centre + half, 0, 100)),
                     "clipped": bool(centre < 0 or centre > 100)})
    return pd.DataFrame(rows, columns=["method", "T", "split", "points", "first_step", "last_step",
                                       "gain_per_doubling", "gain_se", "r2", "fit_at_last", "target_steps",
                                       "extrapolated",
                                       "extrapolated_low", "extrapolated_high", "clipped"])


def native_lines(curve: pd.DataFrame, native_T: dict[str, int]) -> pd.DataFrame:
    """`curve` kept to each method's native budget T (the line a method is compared on)."""
    keep = [native_T.get(m) == T for m, T in zip(curve.method, curve["T"])]
    return curve[keep].reset_index(drop=True)


def fastest_table(curve: pd.DataFrame, levels: int = 3) -> pd.DataFrame:
    """Which method learns fastest per core-hour: per split, every (method, T) line's SR
    interpolated (linearly in log core-hours) at `levels` log-spaced core-hour budgets that all
    lines of the split reach, ranked (1: highest SR at that compute).

    Columns: split, core_hours, method, T, sr, rank. Empty when the lines share no range.
    """
    rows = []
    for split, g in curve.dropna(subset=["core_hours"]).groupby("split"):
        lines = {key: line.sort_values("core_hours") for key, line in g.groupby(["method", "T"]) if len(line) > 1}
        if len(lines) < 1:
            continue
        low = max(line.core_hours.min() for line in lines.values())
        high = min(line.core_hours.max() for line in lines.values())
        if not low <= high:
            continue
        for budget in np.geomspace(low, high, levels) if high > low else [low]:
            srs = {key: float(np.interp(np.log(budget), np.log(line.core_hours), line.sr))
                   for key, line in lines.items()}
            order = sorted(srs, key=lambda k: -srs[k])
            rows += [{"split": split, "core_hours": budget, "method": m, "T": T, "sr": srs[(m, T)],
                      "rank": order.index((m, T)) + 1} for m, T in srs]
    return pd.DataFrame(rows, columns=["split", "core_hours", "method", "T", "sr", "rank"])


def _step_label(step: float, _position: object = None) -> str:
    """2500 -> "2.5k", 40000 -> "40k", 1870000 -> "1.87M"."""
    for size, suffix in ((1e6, "M"), (1e3, "k")):
        if step >= size:
            return f"{step / size:.3g}{suffix}"
    return f"{step:g}"


def compute_plot(curve: pd.DataFrame, path: Path) -> Path:
    """One row of panels per split (`id`, `ood`, `real`, then any other), SR (%) against steps
    (left) and against core-hours (right), log x; one line per (method, T), one colour each, the
    95 % intervals as error bars, the steps ticked where checkpoints were kept."""
    from matplotlib.ticker import FuncFormatter, NullFormatter

    splits = [s for s in _SPLIT_STYLE if s in set(curve.split)] + sorted(set(curve.split) - set(_SPLIT_STYLE))
    fig, axes = plt.subplots(len(splits), 2, figsize=(12, 3.3 * len(splits) + 0.8), sharey=True, squeeze=False)
    lines = list(curve.groupby(["method", "T"]).groups)
    colours = {key: plt.cm.tab10(i % 10) for i, key in enumerate(lines)}
    steps = sorted(set(curve.step))
    for row, split in zip(axes, splits):
        mine = curve[curve.split == split]
        for ax, x, label in ((row[0], "step", "training steps"), (row[1], "core_hours", "core-hours of training")):
            for (method, T), g in mine.groupby(["method", "T"]):
                g = g.sort_values("step")
                ax.errorbar(g[x], g.sr, yerr=[g.sr - g.sr_low, g.sr_high - g.sr], color=colours[(method, T)],
                            marker="o", ms=3, capsize=2, lw=1.3, label=f"{method} T={T}")
            ax.set_xscale("log")
            ax.set_xlabel(label)
            ax.grid(alpha=0.3, which="both")
        row[0].set_xticks(steps)
        row[0].xaxis.set_major_formatter(FuncFormatter(_step_label))
        row[0].xaxis.set_minor_formatter(NullFormatter())
        row[1].xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        row[0].set_ylabel(f"SR on {split} (%)")
        row[0].set_ylim(0, 100)
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=8, ncol=min(len(labels), 5), loc="upper center", bbox_to_anchor=(0.5, 0.965))
    fig.suptitle("Success rate against training compute (one run per method; 95 % intervals over objects)")
    legend_rows = -(-len(labels) // 5)
    fig.tight_layout(rect=(0, 0, 1, 1 - (0.35 + 0.18 * legend_rows) / fig.get_figheight()))
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return path
