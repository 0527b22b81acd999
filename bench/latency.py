"""Sampler latency benchmark: median wall clock of one batch of grasps per (method, T).

The paper's protocol: one object, a batch of 100 grasps, 10 warm-up calls, then the median over
repeats. A timed call is what a robot would wait for: encode the object once, then T steps, so
latency(T) / latency(1) is about (encoder + T step) / (encoder + step). Ratios are taken within
one run, on one machine, so they compare like with like.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from grasp_bench.bench import metrics, registry
from grasp_bench.bench.interface import ObjectObservation

__all__ = ["LatencyRow", "CSV_COLUMNS", "measure_methods", "latency_frame", "format_ratios"]


@dataclass(frozen=True)
class LatencyRow:
    method: str
    T: int
    nfe: int
    latency_ms_median: float
    latency_ms_iqr: float
    torch_threads: int
    encoder_ms: float  # median of `encode` alone, for the bound on latency ratios


def measure_methods(
    methods: list[str] | None,
    budgets: tuple[int, ...],
    observation: ObjectObservation,
    checkpoints: Path | None = None,
    grasps: int = 100,
    warmup: int = 10,
    repeats: int = 20,
) -> list[LatencyRow]:
    """Time every method (None: every one with a checkpoint) at each budget and its native one."""
    rows = []
    for entry, cls, checkpoint in registry.runnable(methods, checkpoints)[0]:
        name, sampler = entry.name, cls.load(checkpoint)
        with sampler.grad_mode():  # the sweep samples under the same declared mode
            encoding = sampler.encode(observation)
            encoder = metrics.measure_latency(lambda: sampler.encode(observation), warmup=warmup, repeats=repeats)
            nfes = {T: sampler.sample(encoding, n=grasps, T=T, seed=0).nfe
                    for T in sorted(set(budgets) | {sampler.native_T})}  # fmt: skip
        for T, nfe in nfes.items():
            stats = metrics.sampler_latency(sampler, observation, grasps, T, warmup, repeats)
            rows.append(LatencyRow(name, T, nfe, stats.median_ms, stats.iqr_ms, stats.torch_threads,
                                   encoder.median_ms))  # fmt: skip
    return rows


CSV_COLUMNS = ["method", "T", "nfe", "latency_ms_median", "latency_ms_iqr"]


def latency_frame(rows: list[LatencyRow]) -> pd.DataFrame:
    """All measured columns (the CSV keeps `CSV_COLUMNS`)."""
    return pd.DataFrame([r.__dict__ for r in rows])


def format_ratios(frame: pd.DataFrame) -> list[str]:
    """Each method's latency at T relative to its own smallest budget, measured in this run, next
    to the bound (encoder + T step) / (encoder + step) implied by its encoder time."""
    lines = []
    for method, rows in frame.groupby("method", sort=False):
        rows = rows.sort_values("T")
        base = rows.iloc[0]
        encoder = float(base.encoder_ms)
        step = max((base.latency_ms_median - encoder) / int(base["T"]), 0.0)
        networked = bool((rows.nfe > 0).any())
        if networked:
            lines.append(f"{method}: encoder {encoder:.2f} ms, one step ~{step:.2f} ms (from T={base['T']})")
        for r in rows.iloc[1:].itertuples():
            ratio = r.latency_ms_median / base.latency_ms_median if base.latency_ms_median > 0 else float("nan")
            line = f"{method}: latency(T={r.T}) / latency(T={base['T']}) = {ratio:.2f}"
            if networked:
                expected = (encoder + r.T * step) / (encoder + base["T"] * step)
                line += f" (encoder + T step predicts {expected:.2f})"
            lines.append(line)
    return lines
