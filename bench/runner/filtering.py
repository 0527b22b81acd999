"""Oversample and filter: a method draws K x N grasps, the cloud filter drops those its
observation rules out, and the first N survivors, in the sampler's own order, are the job's.

What a job through a filter records (`bench.runner.store`, format 4): its row name
`METHOD+FILTER` (its own rows in every table and plot), `oversample` K, `survivors` (how many
of the K N draws the filter kept), NFE as K times the sampler's (each network evaluation is K
times as wide as an unfiltered job's) and a latency that includes the filter. Fewer than N
survivors: the missing grasps are trials of reason `filtered_out` (never simulated, pose NaN),
so they count as failures and the success rate's denominator stays N; no rejected grasp is ever
used to make up the number.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.core.interface import GraspSampler, ObjectObservation
from grasp_bench.bench.runner import metrics
from grasp_bench.sim.cloud_filter import NO_FILTER, CloudFilter

__all__ = ["FILTERED_OUT", "FilteredSample", "row_name", "split_row", "filtered_sample", "filtered_latency", "row_latency"]

_FILTER_SEP = "+"  # joins a method and its filter in a row name

FILTERED_OUT = "filtered_out"
"""Trial reason of each of a job's N grasps that the filter's survivors could not fill."""


def row_name(method: str, filter_name: str) -> str:
    """The name a job's rows carry: the method's own, or `METHOD+FILTER` through a filter."""
    return method if filter_name == NO_FILTER else f"{method}{_FILTER_SEP}{filter_name}"


def split_row(row: str) -> tuple[str, str | None]:
    """`row_name` undone: `graspmf+cloud` -> ("graspmf", "cloud"), `graspmf` -> ("graspmf", None)."""
    method, _, filter_name = row.partition(_FILTER_SEP)
    return method, filter_name or None


@dataclass(frozen=True)
class FilteredSample:
    """A filtered draw.

    Attributes:
        poses: (s, 4, 4) float64, s <= n: the first survivors in the sampler's order.
        nfe: K times the network evaluations of the K n draw.
        survivors: how many of the K n draws the filter kept (may exceed n).
    """

    poses: np.ndarray
    nfe: int
    survivors: int


def filtered_sample(sampler: GraspSampler, encoding: Any, cloud: np.ndarray, n: int, T: int, seed: int,
                    check: CloudFilter, oversample: int) -> FilteredSample:
    """Draw `oversample` x n grasps from `encoding` and keep the first n that `check` passes
    against `cloud` (N, 3), the points the method was shown, in the frame it returns poses in.

    Raises:
        GraspBenchError: the sampler returned another shape than (oversample n, 4, 4).
    """
    drawn = oversample * n
    result = sampler.sample(encoding, n=drawn, T=T, seed=seed)
    if result.poses.shape != (drawn, 4, 4):
        raise GraspBenchError(f"returned poses of shape {result.poses.shape}, expected ({drawn}, 4, 4)")
    keep = check.keep(result.poses, cloud)
    return FilteredSample(result.poses[keep][:n], oversample * result.nfe, int(keep.sum()))


def filtered_latency(sampler: GraspSampler, observation: ObjectObservation, n: int, T: int, check: CloudFilter,
                     oversample: int, warmup: int = 10, repeats: int = 20,
                     threads: int | None = None) -> metrics.LatencyStats:
    """`metrics.sampler_latency` of a filtered job: one call that encodes the object, draws
    `oversample` x n grasps and filters them against the observed cloud."""
    def call() -> np.ndarray:
        poses = sampler.sample(sampler.encode(observation), n=oversample * n, T=T, seed=0).poses
        return check.keep(poses, observation.cloud)

    with sampler.grad_mode():
        return metrics.measure_latency(call, warmup=warmup, repeats=repeats, threads=threads)


def row_latency(sampler: GraspSampler, observation: ObjectObservation, n: int, T: int, check: CloudFilter | None,
                oversample: int, **timing: Any) -> metrics.LatencyStats:
    """The latency of the call a job's row stands for: n raw draws (`check` None), or
    `oversample` x n draws and the filter (`filtered_latency`); `timing`: warmup, repeats, threads."""
    if check is None:
        return metrics.sampler_latency(sampler, observation, n, T, **timing)
    return filtered_latency(sampler, observation, n, T, check, oversample, **timing)
