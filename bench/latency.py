"""Sampler latency benchmark: median wall clock of one batch of grasps per (method, T).

The paper's protocol: one object, a batch of 100 grasps, 10 warm-up calls, then the median over
repeats; the object is encoded once, outside the timed call, as a deployed sampler would do.
Ratios are taken within one run, on one machine, so they compare like with like.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pandas as pd
import torch

from grasp_bench.bench import metrics, registry
from grasp_bench.bench.errors import GraspBenchError
from grasp_bench.bench.interface import GraspSampler, ObjectObservation

__all__ = ["LatencyRow", "measure_methods", "latency_frame", "format_ratios"]


@dataclass(frozen=True)
class LatencyRow:
    method: str
    T: int
    nfe: int
    latency_ms_median: float
    latency_ms_iqr: float
    torch_threads: int


def _load(name: str, checkpoints: Path | None) -> GraspSampler:
    cls = registry.load_class(name)
    ckpt = registry.find_checkpoint(cls, checkpoints)
    if cls.needs_checkpoint and ckpt is None:
        raise GraspBenchError(f"method {name!r} has no checkpoint ({cls.checkpoint_file}); train it first")
    return cls.load(ckpt)


def measure_methods(
    methods: list[str],
    budgets: tuple[int, ...],
    observation: ObjectObservation,
    checkpoints: Path | None = None,
    grasps: int = 100,
    warmup: int = 10,
    repeats: int = 20,
) -> list[LatencyRow]:
    """Time every method at each budget and at its native budget, on one object."""
    rows = []
    for name in methods:
        sampler = _load(name, checkpoints)
        with torch.inference_mode():
            encoding = sampler.encode(observation)
            for T in sorted(set(budgets) | {sampler.native_T}):
                nfe = sampler.sample(encoding, n=grasps, T=T, seed=0).nfe
                stats = metrics.measure_latency(
                    lambda: sampler.sample(encoding, n=grasps, T=T, seed=0), warmup=warmup, repeats=repeats
                )
                rows.append(LatencyRow(name, T, nfe, stats.median_ms, stats.iqr_ms, stats.torch_threads))
    return rows


def latency_frame(rows: list[LatencyRow]) -> pd.DataFrame:
    """Rows as the CSV's columns: method,T,nfe,latency_ms_median,latency_ms_iqr."""
    return pd.DataFrame([r.__dict__ for r in rows])[["method", "T", "nfe", "latency_ms_median", "latency_ms_iqr"]]


def format_ratios(frame: pd.DataFrame) -> list[str]:
    """Each method's latency at T relative to its own smallest budget, measured in this run."""
    lines = []
    for method, rows in frame.groupby("method", sort=False):
        rows = rows.sort_values("T")
        base = rows.iloc[0]
        for r in rows.iloc[1:].itertuples():
            ratio = r.latency_ms_median / base.latency_ms_median if base.latency_ms_median > 0 else float("nan")
            lines.append(f"{method}: latency(T={r.T}) / latency(T={base['T']}) = {ratio:.2f}")
    return lines
