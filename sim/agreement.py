"""Agreement of simulated verdicts with reference labels (e.g. ACRONYM's FleX labels)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Agreement:
    """Confusion counts of predicted success against labels (positive = success)."""

    tp: int
    fn: int
    fp: int
    tn: int

    @classmethod
    def of(cls, predicted: np.ndarray, labels: np.ndarray) -> Agreement:
        """Args: predicted, labels: (n,) bool-like."""
        pred, lab = np.asarray(predicted, dtype=bool), np.asarray(labels, dtype=bool)
        if pred.shape != lab.shape:
            raise ValueError(f"shape mismatch: {pred.shape} vs {lab.shape}")
        return cls(int((pred & lab).sum()), int((~pred & lab).sum()),
                   int((pred & ~lab).sum()), int((~pred & ~lab).sum()))

    @property
    def n(self) -> int:
        return self.tp + self.fn + self.fp + self.tn

    @property
    def accuracy(self) -> float:
        return (self.tp + self.tn) / self.n if self.n else float("nan")

    @property
    def tpr(self) -> float:
        """Simulated success rate on label-positive grasps."""
        return self.tp / (self.tp + self.fn) if self.tp + self.fn else float("nan")

    @property
    def tnr(self) -> float:
        """Simulated failure rate on label-negative grasps."""
        return self.tn / (self.tn + self.fp) if self.tn + self.fp else float("nan")

    @property
    def balanced_accuracy(self) -> float:
        """Mean of TPR and TNR (NaN-free when one class is missing: the other's rate)."""
        rates = [r for r in (self.tpr, self.tnr) if not np.isnan(r)]
        return float(np.mean(rates)) if rates else float("nan")

    def table(self) -> str:
        """Confusion matrix as text: rows = label, columns = simulated outcome."""
        return (f"               sim success  sim fail\n"
                f"label success  {self.tp:11d}  {self.fn:8d}\n"
                f"label fail     {self.fp:11d}  {self.tn:8d}")


def stratified_subset(labels: np.ndarray, per_class: int, seed: int = 0) -> np.ndarray:
    """Sorted indices of up to `per_class` positives and `per_class` negatives (fixed seed)."""
    rng = np.random.default_rng(seed)
    labels = np.asarray(labels, dtype=bool)
    picks = [rng.permutation(np.flatnonzero(labels == value))[:per_class]
             for value in (True, False)]
    return np.sort(np.concatenate(picks))
