"""Sampler latency benchmark: median wall clock of one batch of grasps per (method, T).

The paper's protocol: one object, a batch of 100 grasps, 10 warm-up calls, then the median over
repeats. A timed call is what a robot would wait for: encode the object once, then T steps, so
latency(T) / latency(1) is about (encoder + T step) / (encoder + step). Ratios are taken within
one run, on one machine, so they compare like with like. Every timing runs with torch pinned to
one thread count (`--threads`, default 1: with a second thread on a 2-core machine with one core
busy, the encoder timed 13x slower), recorded with each figure beside the other processes' load
while timing. The encoder and the T steps are also timed apart, to show the encoder's share.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from grasp_bench.bench.runner import metrics
from grasp_bench.bench.core import registry
from grasp_bench.bench.core.interface import ObjectObservation

__all__ = ["LatencyRow", "CSV_COLUMNS", "measure_methods", "latency_frame", "format_ratios", "format_shares",
           "parse_against", "against_column", "cpu_description"]


@dataclass(frozen=True)
class LatencyRow:
    """One (method, T) of `bench latency`; times in milliseconds, medians over the repeats.

    Attributes:
        latency_ms_median, latency_ms_iqr: the timed call (encode once, then T steps).
        torch_threads: torch's thread count while timing (`threads` of `measure_methods`).
        encoder_ms: `encode` alone, once per method (the same for each T).
        sample_ms: `sample` alone from a ready encoding, at this T.
        encoder_share: encoder_ms / (encoder_ms + sample_ms), the encoder's part of a call.
        other_load: other processes' CPU use, in cores, while this T was timed (None: unknown).
        busy: the machine was busy while timing (`machine_load.is_busy`): figures may be inflated.
    """

    method: str
    T: int
    nfe: int
    latency_ms_median: float
    latency_ms_iqr: float
    torch_threads: int
    encoder_ms: float
    sample_ms: float
    encoder_share: float
    other_load: float | None
    busy: bool


def measure_methods(
    methods: list[str] | None,
    budgets: tuple[int, ...],
    observation: ObjectObservation,
    checkpoints: Path | None = None,
    grasps: int = 100,
    warmup: int = 10,
    repeats: int = 20,
    threads: int = 1,
    device: str = "cpu",
) -> list[LatencyRow]:
    """Time every method (None: every one with a checkpoint) at each budget and its native one,
    with torch pinned to `threads` for every timing (restored after), each sampler on `device`."""
    rows = []
    for entry, cls, checkpoint in registry.runnable(methods, checkpoints)[0]:
        name, sampler = entry.name, cls.load(checkpoint, device=device)
        with sampler.grad_mode():  # the sweep samples under the same declared mode
            encoding = sampler.encode(observation)
            encoder = metrics.measure_latency(lambda: sampler.encode(observation), warmup=warmup,
                                              repeats=repeats, threads=threads)  # fmt: skip
            Ts = sorted(set(budgets) | {sampler.native_T})
            nfes = {T: sampler.sample(encoding, n=grasps, T=T, seed=0).nfe for T in Ts}
            steps = {T: metrics.measure_latency(lambda T=T: sampler.sample(encoding, n=grasps, T=T, seed=0),
                                                warmup=warmup, repeats=repeats, threads=threads)
                     for T in Ts}  # fmt: skip
        for T, nfe in nfes.items():
            stats = metrics.sampler_latency(sampler, observation, grasps, T, warmup, repeats, threads=threads)
            loads = [s.other_load for s in (encoder, steps[T], stats) if s.other_load is not None]
            parts = encoder.median_ms + steps[T].median_ms
            rows.append(LatencyRow(
                name, T, nfe, stats.median_ms, stats.iqr_ms, stats.torch_threads, encoder.median_ms,
                steps[T].median_ms, encoder.median_ms / parts if parts > 0 else float("nan"),
                max(loads) if loads else None, encoder.busy or steps[T].busy or stats.busy,
            ))  # fmt: skip
    return rows


CSV_COLUMNS = ["method", "T", "nfe", "latency_ms_median", "latency_ms_iqr", "torch_threads", "encoder_ms",
               "sample_ms", "encoder_share", "other_load", "busy"]


def latency_frame(rows: list[LatencyRow]) -> pd.DataFrame:
    """One row per (method, T), the columns of `LatencyRow` (= `CSV_COLUMNS`)."""
    return pd.DataFrame([r.__dict__ for r in rows], columns=CSV_COLUMNS)


def format_shares(frame: pd.DataFrame) -> list[str]:
    """Per (method, T) with a network: how the call splits between the encoder and the T steps."""
    return [f"{r.method} T={r.T}: encoder {r.encoder_ms:.2f} ms + sampling {r.sample_ms:.2f} ms; "
            f"the encoder is {100 * r.encoder_share:.0f}% of it"
            for r in frame.itertuples() if r.nfe > 0]


def format_ratios(frame: pd.DataFrame) -> list[str]:
    """Each method's latency at T relative to its own smallest budget, measured in this run, next
    to the bound (encoder + NFE(T) eval) / (encoder + NFE(T0) eval) implied by its encoder time
    and the cost of one network evaluation at that smallest budget (both timed alone). Counting
    evaluations rather than steps keeps the bound right for samplers with a fixed number of
    evaluations on top of the T steps (e.g. `se3dif-fit`'s fitting steps)."""
    lines = []
    for method, rows in frame.groupby("method", sort=False):
        rows = rows.sort_values("T")
        base = rows.iloc[0]
        encoder = float(base.encoder_ms)
        networked = int(base.nfe) > 0  # the smallest budget's NFE: zero only without a network
        if networked:
            evaluation = float(base.sample_ms) / int(base.nfe)  # sampling timed alone, not call - encoder
            lines.append(f"{method}: encoder {encoder:.2f} ms, one network evaluation ~{evaluation:.2f} ms "
                         f"(from T={base['T']}, {int(base.nfe)} NFE)")
        for r in rows.iloc[1:].itertuples():
            ratio = r.latency_ms_median / base.latency_ms_median if base.latency_ms_median > 0 else float("nan")
            line = f"{method}: latency(T={r.T}) / latency(T={base['T']}) = {ratio:.2f}"
            if networked:
                expected = (encoder + r.nfe * evaluation) / (encoder + int(base.nfe) * evaluation)
                line += f" (encoder + NFE evaluations predicts {expected:.2f})"
            lines.append(line)
    return lines


def parse_against(text: str) -> tuple[str, int]:
    """`METHOD:T` (the call every latency is divided by, e.g. `graspmf:5`) as (method, T).

    Raises:
        ValueError: not of that form, or T not a positive integer.
    """
    method, sep, T = text.rpartition(":")
    if not sep or not method or not T.strip().isdigit() or int(T) < 1:
        raise ValueError(f"expected METHOD:T with T a positive integer (e.g. graspmf:5), got {text!r}")
    return method.strip(), int(T)


def against_column(frame: pd.DataFrame, method: str, T: int) -> pd.Series | None:
    """Each row's latency divided by that of (`method`, `T`) in the same run (the speed-up of
    that call over each row's is its inverse); None when the run did not time that call."""
    match = frame[(frame.method == method) & (frame["T"] == T)]
    if match.empty or not match.latency_ms_median.iloc[0] > 0:
        return None
    return frame.latency_ms_median / float(match.latency_ms_median.iloc[0])


def cpu_description() -> str:
    """The CPU model (from /proc/cpuinfo where there is one) and the cores this process may use."""
    import platform

    from grasp_bench.bench.runner.machine_load import machine_cores

    model = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            model = next((line.split(":", 1)[1].strip() for line in f if line.startswith("model name")), model)
    except OSError:
        pass
    return f"{model}, {machine_cores()} cores"
