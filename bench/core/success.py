"""Success rate across objects: the paper's mean ± std and a percentile bootstrap interval.

Light on purpose (numpy only): reports import it without torch.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["SuccessSummary", "summarize_success"]


@dataclass(frozen=True)
class SuccessSummary:
    """Success rate across objects: mean, std (ddof 0, as in the paper) and a bootstrap 95% CI."""

    mean: float
    std: float
    ci_low: float
    ci_high: float
    n_objects: int


def summarize_success(per_object_sr: Sequence[float], n_boot: int = 2000, seed: int = 0) -> SuccessSummary:
    """Mean ± std of per-object success rates and a percentile bootstrap interval over objects.

    Args:
        per_object_sr: (K,) success rate of each object, in [0, 1].
    """
    sr = np.asarray(per_object_sr, dtype=np.float64)
    if sr.size == 0:
        nan = float("nan")
        return SuccessSummary(nan, nan, nan, nan, 0)
    rng = np.random.default_rng(seed)
    boot = sr[rng.integers(0, sr.size, size=(n_boot, sr.size))].mean(axis=1)
    low, high = np.percentile(boot, [2.5, 97.5])
    return SuccessSummary(float(sr.mean()), float(sr.std()), float(low), float(high), int(sr.size))
