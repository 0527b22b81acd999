"""The GraspMF paper's published numbers, and the table that sets this store's rows beside them.

The figures are those of "Fast Generative Grasping via Lie Group-Constrained MeanFlow" (ACRONYM,
IsaacGym, one GPU): its headline table (each method at its authors' sampling budget, GraspMF at
T = 1 and 5) and its ablation table (T = 5). They are data for comparison, never measured here;
the rows are keyed by the registered method names that reimplement them.
"""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

__all__ = ["PaperRow", "PAPER_SOURCE", "PAPER_ROWS", "paper_table"]

PAPER_SOURCE = ("GraspMF paper (Fast Generative Grasping via Lie Group-Constrained MeanFlow), "
                "Table 1 (main) and the ablation table; ACRONYM, one GPU")


@dataclass(frozen=True)
class PaperRow:
    """One published row: SR in %, EMD, latency for 100 grasps in ms (None where not published)."""

    method: str
    T: int
    table: str  # "main" or "ablation"
    sr_id: float
    sr_ood: float
    emd_id: float
    emd_ood: float
    nfe: int | None = None
    latency_ms: float | None = None


PAPER_ROWS: tuple[PaperRow, ...] = (
    PaperRow("se3dif", 70, "main", 70.40, 57.60, 0.4649, 0.4880, 140, 600.1),
    PaperRow("bridger", 40, "main", 59.38, 63.77, 0.6057, 0.5589, 40, 120.6),
    PaperRow("egf", 20, "main", 85.48, 65.09, 0.3866, 0.4805, 80, 187.9),
    PaperRow("vsigd", 70, "main", 68.57, 69.05, 0.4966, 0.4675, 140, 1124.4),
    PaperRow("graspmf", 5, "main", 87.40, 71.73, 0.3702, 0.4191, 5, 15.5),
    PaperRow("graspmf", 1, "main", 81.11, 66.34, 0.3698, 0.4218, 1, 6.3),
    PaperRow("graspmf", 5, "ablation", 87.40, 71.73, 0.3702, 0.4191),
    PaperRow("graspmf-nosdf", 5, "ablation", 83.62, 66.60, 0.3865, 0.4278),
    PaperRow("graspmf-nosched", 5, "ablation", 85.02, 65.95, 0.3777, 0.4235),
    PaperRow("graspmf-gs", 5, "ablation", 87.51, 67.05, 0.3790, 0.4259),
)


def _here(budgets: pd.DataFrame, method: str, T: int, split: str, column: str) -> float:
    row = budgets[(budgets.method == method) & (budgets["T"] == T) & (budgets.split == split)]
    return float(row[column].iloc[0]) if len(row) else float("nan")


def paper_table(budgets: pd.DataFrame, table: str = "main") -> pd.DataFrame:
    """The paper's rows of `table` ("main" or "ablation") that this store swept, each beside the
    store's figures for the same method and T: SR % (mean across objects) and EMD on `id` and
    `ood`, NFE, and latency (the paper's on a GPU, the store's sweep latency on this machine).
    Empty when the store has none of them."""
    records = []
    for p in (r for r in PAPER_ROWS if r.table == table):
        if not ((budgets.method == p.method) & (budgets["T"] == p.T)).any():
            continue
        here = {split: {c: _here(budgets, p.method, p.T, split, c) for c in ("sr_mean", "emd_mean")}
                for split in ("id", "ood")}  # fmt: skip
        rows = budgets[(budgets.method == p.method) & (budgets["T"] == p.T)]
        rec = {"method": p.method, "T": p.T}
        if table == "main":
            rec |= {"paper NFE": p.nfe, "NFE": int(rows.nfe.max()) if rows.nfe.notna().any() else None}
        rec |= {"paper SR ID (%)": p.sr_id, "SR ID (%)": round(100 * here["id"]["sr_mean"], 1),
                "paper SR OOD (%)": p.sr_ood, "SR OOD (%)": round(100 * here["ood"]["sr_mean"], 1),
                "paper EMD ID": p.emd_id, "EMD ID": round(here["id"]["emd_mean"], 4),
                "paper EMD OOD": p.emd_ood, "EMD OOD": round(here["ood"]["emd_mean"], 4)}  # fmt: skip
        if table == "main":
            latency = rows.latency_ms.median()
            rec |= {"paper latency ms (GPU)": p.latency_ms,
                    "latency ms (here)": round(float(latency), 1) if pd.notna(latency) else None}
        records.append(rec)
    return pd.DataFrame(records)
