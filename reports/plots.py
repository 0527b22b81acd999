"""Budget-sweep and Pareto plots (matplotlib, Agg): one PNG each."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from grasp_bench.bench.runner.filtering import split_row  # noqa: E402

__all__ = ["budget_plot", "pareto_front", "pareto_plot"]

# Label offsets (points) tried in turn for a point's T label, nearest first: the first that
# overlaps no label already drawn is kept, so a cluster of budgets at close latencies stays readable.
_LABEL_OFFSETS = tuple((dx * r, dy * r - 3) for r in (1, 2, 3, 4)
                       for dx, dy in ((4, 4), (4, -4), (-12, 4), (-12, -4), (4, 0), (-12, 0), (0, 7), (0, -7)))


def _base(method: str) -> str:
    """The method a row draws for: `graspmf+cloud` is `graspmf` through a filter."""
    return split_row(method)[0]


def _colors(methods: list[str]) -> dict[str, tuple]:
    """One colour per method, a filtered row (`METHOD+FILTER`) in its method's colour."""
    cmap = plt.get_cmap("tab10")
    bases = list(dict.fromkeys(_base(m) for m in methods))
    return {m: cmap(bases.index(_base(m)) % 10) for m in methods}


def _line_style(method: str) -> str:
    """Raw draws solid, a filtered row dashed."""
    return "-" if split_row(method)[1] is None else "--"


def _place_labels(ax, points: list[tuple[float, float, str]]) -> None:
    """Annotate each (x, y, text) at the first of `_LABEL_OFFSETS` whose box overlaps no label
    placed before it; where every offset does, at the one that overlaps the least."""
    renderer = ax.figure.canvas.get_renderer()
    placed = []

    def overlap(box) -> float:
        return sum(max(0.0, min(box.x1, o.x1) - max(box.x0, o.x0)) * max(0.0, min(box.y1, o.y1) - max(box.y0, o.y0))
                   for o in placed)

    for x, y, text in points:
        tried = []
        for offset in _LABEL_OFFSETS:
            label = ax.annotate(text, (x, y), fontsize=6, xytext=offset, textcoords="offset points")
            box = label.get_window_extent(renderer)
            label.remove()
            tried.append((overlap(box), offset))
            if tried[-1][0] == 0:
                break
        best = min(tried, key=lambda t: t[0])[1]
        placed.append(ax.annotate(text, (x, y), fontsize=6, xytext=best, textcoords="offset points")
                      .get_window_extent(renderer))


def budget_plot(budgets: pd.DataFrame, column: str, ylabel: str, path: Path, log_y: bool = False,
                scale: float = 1.0, err: str | None = None, band: tuple[str, str] | None = None) -> Path:
    """`column` against T (log x), one panel per split, one line per method (a level across
    the budgets for a sampler that ran once), with a band: between the columns `band` names
    (low, high; e.g. the SR's bootstrap interval, which stays within 0-100 %), else ±`err`."""
    splits = sorted(budgets.split.unique())
    fig, axes = plt.subplots(1, len(splits), figsize=(5.6 * len(splits), 4.2), squeeze=False, sharey=True)
    colors = _colors(sorted(budgets.method.unique()))
    all_T = sorted(budgets["T"].unique())
    for ax, split in zip(axes[0], splits):
        for method, rows in budgets[budgets.split == split].sort_values("T").groupby("method"):
            y = scale * rows[column].to_numpy(dtype=float)
            if len(rows) == 1 and len(all_T) > 1:
                # A sampler that ignores T (oracle, prior) ran once: a level across all budgets.
                ax.hlines(y[0], all_T[0], all_T[-1], colors=[colors[method]], linestyles=":", alpha=0.8,
                          label=f"{method} (any T)")
                continue
            ax.plot(rows["T"], y, _line_style(method), marker="o", ms=3, color=colors[method], label=method)
            if band is not None and set(band) <= set(rows.columns):
                low, high = (scale * rows[c].to_numpy(dtype=float) for c in band)
                ax.fill_between(rows["T"], low, high, color=colors[method], alpha=0.08)
            elif err is not None:
                e = scale * rows[err].to_numpy(dtype=float)
                ax.fill_between(rows["T"], y - e, y + e, color=colors[method], alpha=0.08)
        ax.set_xscale("log")
        if log_y:
            ax.set_yscale("log")
        ax.set_xticks(all_T, [str(t) for t in all_T])
        ax.set_xlabel("budget T (steps)")
        ax.set_title(split.upper())
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].set_ylabel(ylabel)
    _legend_of_all_panels(axes[0])
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _legend_of_all_panels(axes) -> None:
    """One legend, on the last panel, with every label drawn on any panel (a method swept on
    one split only still gets its entry)."""
    labelled: dict[str, object] = {}
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            labelled.setdefault(label, handle)
    axes[-1].legend(list(labelled.values()), list(labelled), fontsize=7, ncol=2)


def pareto_front(latency: np.ndarray, score: np.ndarray) -> np.ndarray:
    """Indices of the points no other point beats in both lower latency and higher score,
    sorted by latency."""
    order = np.lexsort((-score, latency))
    front, best = [], -np.inf
    for i in order:
        if score[i] > best:
            front.append(i)
            best = score[i]
    return np.asarray(front, dtype=int)


def pareto_plot(budgets: pd.DataFrame, path: Path, grasps: int | str = 100,
                references: set[str] | frozenset[str] = frozenset()) -> Path:
    """Success rate against latency (log x) for every (method, T), one panel per split, with the
    Pareto frontier of the methods not in `references` (the reference samplers, raw or
    filtered) drawn: one over the raw draws and, when the rows include filtered ones
    (`METHOD+FILTER`), one over those."""
    splits = sorted(budgets.split.unique())
    fig, axes = plt.subplots(1, len(splits), figsize=(5.6 * len(splits), 4.2), squeeze=False)
    colors = _colors(sorted(budgets.method.unique()))
    labels: dict[object, list[tuple[float, float, str]]] = {}
    for ax, split in zip(axes[0], splits):
        rows = budgets[(budgets.split == split) & budgets.latency_ms.notna()]
        labels[ax] = []
        for method, m in rows.sort_values("T").groupby("method"):
            # Each method's budgets joined in order of T: raw draws solid, a filtered row dashed.
            ax.plot(m.latency_ms, 100 * m.sr_mean, _line_style(method), marker="o", ms=4, color=colors[method],
                    label=method, zorder=3, lw=1)
            labels[ax] += [(r.latency_ms, 100 * r.sr_mean, f"T={r['T']}") for _, r in m.iterrows()]
        # The reference samplers (ground truth, prior) are bounds, not contenders for the frontier.
        # With filtered rows, the raw draws and the filtered rows each have their own frontier:
        # the second says which method is worth its latency once every method must oversample.
        contenders = rows[~rows.method.map(lambda m: split_row(m)[0]).isin(references)]
        filtered = contenders.method.map(lambda m: split_row(m)[1] is not None)
        fronts = [(contenders[~filtered], "-", "Pareto frontier (methods)")]
        if filtered.any():
            fronts = [(contenders[~filtered], "-", "Pareto frontier (raw draws)"),
                      (contenders[filtered], "--", "Pareto frontier (filtered rows)")]
        for group, style, label in fronts:
            if len(group):
                lat, sr = group.latency_ms.to_numpy(float), 100 * group.sr_mean.to_numpy(float)
                front = pareto_front(lat, sr)
                ax.step(lat[front], sr[front], style, where="post", color="k", lw=1, alpha=0.6, marker="_",
                        label=label)
        ax.set_xscale("log")
        ax.set_xlabel(f"latency for {grasps} grasps (ms)")
        ax.set_ylabel("success rate (%)")
        ax.set_title(split.upper())
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    for ax, points in labels.items():  # once the layout is final: the boxes are measured where they are drawn
        _place_labels(ax, sorted(points))
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
