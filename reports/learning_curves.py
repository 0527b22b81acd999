"""The validation curve of a training run (`<checkpoint>.validation.csv`) as one PNG.

Three panels against the optimisation step, one line per budget T found in the CSV: the share
of samples within 20 degrees and 2 cm of a positive, the nearest-positive rotation error and the
grasp-centre error (columns `T{T}_within`, `T{T}_rot_deg`, `T{T}_centre_cm`, see
`grasp_bench.methods.common.validation`); dashed, where the CSV has it, the share on training
objects shown as fresh surface samples (`train_T{T}_within`: memorisation shows as a gap).
"""

from __future__ import annotations

import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

from grasp_bench.bench.core.atomic import atomic_path  # noqa: E402

__all__ = ["plot_validation_curve"]

_PANELS = (("within", "share within 20° and 2 cm"), ("rot_deg", "rotation error (°)"),
           ("centre_cm", "centre error (cm)"))  # fmt: skip


def plot_validation_curve(csv_path: Path, png_path: Path | None = None, title: str | None = None) -> Path:
    """Plot a validation CSV; writes `png_path` (default: the CSV's path with `.png`) atomically.

    Raises:
        ValueError: the CSV has no rows or no `T{T}_within` column.
    """
    table = pd.read_csv(csv_path)
    budgets = sorted({int(m.group(1)) for c in table.columns if (m := re.fullmatch(r"T(\d+)_within", c))})
    if table.empty or not budgets:
        raise ValueError(f"{csv_path}: no validation rows to plot")
    png_path = Path(png_path) if png_path is not None else Path(csv_path).with_suffix(".png")
    fig, axes = plt.subplots(1, len(_PANELS), figsize=(12, 3.4))
    for ax, (metric, label) in zip(axes, _PANELS):
        for T in budgets:
            line, = ax.plot(table["step"], table[f"T{T}_{metric}"], marker="o", ms=3, label=f"T = {T}")
            fresh = f"train_T{T}_{metric}"  # training objects as fresh surface samples
            if fresh in table.columns:
                ax.plot(table["step"], table[fresh], ls="--", color=line.get_color(),
                        label=f"T = {T}, train objects, fresh samples")
        ax.set_xlabel("step")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].set_ylim(0, 1)
    axes[0].legend()
    fig.suptitle(title or Path(csv_path).stem)
    fig.tight_layout()
    with atomic_path(png_path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return png_path
