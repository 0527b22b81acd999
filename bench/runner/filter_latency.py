"""`bench latency --filter`: what a filtered row's call costs, and how much of it is the filter.

A filtered job (`sweep --filter`, rows `METHOD+FILTER`) waits for one call that encodes the
object, draws K x N grasps and filters them against the observed cloud
(`filtering.filtered_latency`, the figure the sweep stores). Beside that call this times the
same draw without the filter and the filter alone on the poses of one draw, all in one run on
one object with torch pinned to one thread count, so what the filter adds is a ratio taken on one
machine at one moment: `x_draw` = filter / draw, and `filter_share` = filter / filtered call.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from grasp_bench.bench.core import registry
from grasp_bench.bench.core.interface import ObjectObservation
from grasp_bench.bench.runner import metrics
from grasp_bench.bench.runner.filtering import filtered_latency, row_name
from grasp_bench.sim.cloud_filter import CloudFilter

__all__ = ["FilterLatencyRow", "FILTER_CSV_COLUMNS", "measure_filtered", "filter_latency_frame",
           "format_filter_costs"]


@dataclass(frozen=True)
class FilterLatencyRow:
    """One filtered (method, T) of `bench latency --filter`; times in ms, medians over the repeats.

    Attributes:
        method: the row's name, `METHOD+FILTER`.
        T: the sampler's budget.
        oversample, drawn: K, and the K N grasps one call draws.
        nfe: K times the sampler's network evaluations at T (each is K times as wide).
        latency_ms_median, latency_ms_iqr: the filtered call (encode, draw K N, filter).
        draw_ms: the same call without the filter (encode, draw K N).
        filter_ms: the filter alone, on the K N poses of one draw.
        x_draw: filter_ms / draw_ms, what filtering adds to the draw it filters.
        filter_share: filter_ms / latency_ms_median, the filter's part of the filtered call.
        kept: how many of those K N poses the filter passed.
        torch_threads: torch's thread count while timing.
        other_load, busy: as in `latency.LatencyRow`, the worst of the three timings.
    """

    method: str
    T: int
    oversample: int
    drawn: int
    nfe: int
    latency_ms_median: float
    latency_ms_iqr: float
    draw_ms: float
    filter_ms: float
    x_draw: float
    filter_share: float
    kept: int
    torch_threads: int
    other_load: float | None
    busy: bool


FILTER_CSV_COLUMNS = list(FilterLatencyRow.__dataclass_fields__)


def measure_filtered(methods: list[str] | None, budgets: tuple[int, ...], observation: ObjectObservation,
                     check: CloudFilter, filter_name: str, oversample: int, checkpoints: Path | None = None,
                     grasps: int = 100, warmup: int = 10, repeats: int = 20, threads: int = 1,
                     device: str = "cpu") -> list[FilterLatencyRow]:
    """Time every method (None: every one with a checkpoint) through `check` at each budget and
    its native one, drawing `oversample` x `grasps` grasps per call against `observation.cloud`."""
    rows = []
    drawn = oversample * grasps
    for entry, cls, checkpoint in registry.runnable(methods, checkpoints)[0]:
        sampler = cls.load(checkpoint, device=device)
        for T in sorted(set(budgets) | {sampler.native_T}):
            with sampler.grad_mode():
                result = sampler.sample(sampler.encode(observation), n=drawn, T=T, seed=0)
            poses = result.poses
            whole = filtered_latency(sampler, observation, grasps, T, check, oversample, warmup, repeats, threads)
            draw = metrics.sampler_latency(sampler, observation, drawn, T, warmup, repeats, threads=threads)
            alone = metrics.measure_latency(lambda: check.keep(poses, observation.cloud), warmup=warmup,
                                            repeats=repeats, threads=threads)  # fmt: skip
            timings = (whole, draw, alone)
            loads = [s.other_load for s in timings if s.other_load is not None]
            rows.append(FilterLatencyRow(
                row_name(entry.name, filter_name), T, oversample, drawn, oversample * result.nfe, whole.median_ms,
                whole.iqr_ms, draw.median_ms, alone.median_ms,
                _ratio(alone.median_ms, draw.median_ms), _ratio(alone.median_ms, whole.median_ms),
                int(check.keep(poses, observation.cloud).sum()), whole.torch_threads,
                max(loads) if loads else None, any(s.busy for s in timings),
            ))  # fmt: skip
    return rows


def _ratio(part: float, whole: float) -> float:
    return part / whole if whole > 0 else float("nan")


def filter_latency_frame(rows: list[FilterLatencyRow]) -> pd.DataFrame:
    """One row per filtered (method, T), the columns of `FilterLatencyRow`."""
    return pd.DataFrame([r.__dict__ for r in rows], columns=FILTER_CSV_COLUMNS)


def format_filter_costs(frame: pd.DataFrame) -> list[str]:
    """Per filtered (method, T): the filter's cost beside the draw it filters."""
    return [f"{r.method} T={r.T}: drawing {r.drawn} grasps {r.draw_ms:.2f} ms, filtering them {r.filter_ms:.2f} ms "
            f"({100 * r.x_draw:.1f}% of the draw), {r.kept} kept; the filtered call {r.latency_ms_median:.2f} ms"
            for r in frame.itertuples()]
