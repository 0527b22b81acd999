"""Benchmark metrics: success rate across objects, EMD to ground truth, latency.

Conventions follow the GraspMF paper: success rate (SR) per object over its sampled grasps, then
mean ± std across objects; EMD between the sampled set and as many ground-truth positives, solved
exactly (POT) on d((R, p), (R', p')) = |log(R^T R')| + lam |p - p'| with lam = 0.1.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import ot
import torch

from grasp_bench.bench.core.devices import synchronize
from grasp_bench.bench.core.interface import GraspSampler, ObjectObservation
from grasp_bench.bench.core.lie import pose_distance
from grasp_bench.bench.runner.machine_load import LoadMonitor, LoadReading, is_busy
from grasp_bench.bench.core.success import SuccessSummary, summarize_success
from grasp_bench.bench.core.threads import pinned_threads

__all__ = [
    "CENTRE_DEPTH",
    "nearest_positive_errors",
    "SuccessSummary",
    "summarize_success",
    "grasp_cost_matrix",
    "emd",
    "gt_emd_floor",
    "LatencyStats",
    "measure_latency",
]

# Rotation by pi about the approach (z) axis: the parallel-jaw gripper looks the same after it.
_FLIP_Z = np.diag([-1.0, -1.0, 1.0, 1.0])


def grasp_cost_matrix(
    a: np.ndarray, b: np.ndarray, lam: float = 0.1, symmetric: bool = False
) -> np.ndarray:
    """Pairwise grasp distances d(a_i, b_j), float64.

    Args:
        a: (n, 4, 4) poses; b: (m, 4, 4) poses.
        lam: weight of the translation term (metres).
        symmetric: also compare with b_j rotated by pi about its approach axis and keep the
            smaller cost (the gripper's 180-degree symmetry).
    Returns:
        (n, m) cost matrix.
    """
    A = torch.from_numpy(np.asarray(a, dtype=np.float64))
    candidates = [np.asarray(b, dtype=np.float64)]
    if symmetric:
        candidates.append(candidates[0] @ _FLIP_Z)
    costs = []
    for B_np in candidates:
        B = torch.from_numpy(B_np)
        costs.append(
            pose_distance(
                A[:, None, :3, :3], A[:, None, :3, 3], B[None, :, :3, :3], B[None, :, :3, 3], lam=lam
            ).numpy()
        )
    return np.minimum.reduce(costs)


def emd(a: np.ndarray, b: np.ndarray, lam: float = 0.1, symmetric: bool = False) -> float:
    """Exact earth mover's distance between two grasp sets with uniform weights (`ot.emd2`).

    Args:
        a: (n, 4, 4); b: (m, 4, 4). Sizes may differ (the transport plan then splits mass).
    Returns:
        The distance, or NaN when it cannot be computed: a cost that is not finite (a NaN or
        infinite pose) or a transport problem the solver did not solve. Never a made-up 0.
    """
    if len(a) == 0 or len(b) == 0:
        raise ValueError("EMD needs two non-empty grasp sets")
    M = grasp_cost_matrix(a, b, lam=lam, symmetric=symmetric)
    if not np.isfinite(M).all():
        return float("nan")
    wa = np.full(len(a), 1.0 / len(a))
    wb = np.full(len(b), 1.0 / len(b))
    cost, log = ot.emd2(wa, wb, M, log=True)
    return float(cost) if log.get("warning") is None else float("nan")


def gt_emd_floor(
    positives: np.ndarray, n: int, seed: int | Sequence[int] = 0, lam: float = 0.1, symmetric: bool = False
) -> float:
    """EMD between two independent size-n draws (with replacement) of the ground-truth positives.

    The value a perfect sampler would reach with n grasps: the floor to read an EMD against.
    """
    rng = np.random.default_rng(seed)
    first = positives[rng.integers(0, len(positives), size=n)]
    second = positives[rng.integers(0, len(positives), size=n)]
    return emd(first, second, lam=lam, symmetric=symmetric)


@dataclass(frozen=True)
class LatencyStats:
    """Wall-clock latency of one call, over repeats after warm-up (milliseconds).

    Attributes:
        torch_threads: torch's intra-op thread count while timing.
        load: other processes' CPU use while timing (None: not measured).
        busy: `machine_load.is_busy` said the figures may be inflated.
    """

    median_ms: float
    iqr_ms: float
    repeats: int
    torch_threads: int
    load: LoadReading | None = None
    busy: bool = False

    @property
    def other_load(self) -> float | None:
        """Other processes' load while timing, in cores (None: not measured)."""
        return self.load.others if self.load is not None else None


WARMUP_SECONDS = 2.0  # warm-up ends after this long (and >= MIN_WARMUP calls), even before `warmup` calls
MIN_WARMUP = 2


def measure_latency(fn: Callable[[], object], warmup: int = 10, repeats: int = 20,
                    threads: int | None = None, warmup_seconds: float = WARMUP_SECONDS) -> LatencyStats:
    """Median and inter-quartile range of `fn()`'s wall-clock time after a warm-up.

    The warm-up (caches, allocator, lazy initialisation) is `warmup` calls, or fewer once
    `warmup_seconds` have passed and `MIN_WARMUP` calls are made: a 4-second Langevin run is
    warm after two calls, and ten would cost the sweep a minute per budget.

    Args:
        threads: pin torch to this many threads while timing (restored after) and watch the
            machine's load meanwhile (`machine_load.LoadMonitor`); None: time as things are.
    """
    pinned = pinned_threads(threads) if threads is not None else contextlib.nullcontext()
    monitor = LoadMonitor() if threads is not None else None
    with pinned, monitor or contextlib.nullcontext():
        warm_since = time.perf_counter()
        for done in range(warmup):
            if done >= MIN_WARMUP and time.perf_counter() - warm_since >= warmup_seconds:
                break
            fn()
            synchronize()
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            fn()
            synchronize()  # GPU work is queued: time it, not its launch
            times.append((time.perf_counter() - start) * 1e3)
        used = torch.get_num_threads()
    q1, median, q3 = np.percentile(times, [25, 50, 75])
    reading = monitor.reading if monitor is not None else None
    return LatencyStats(float(median), float(q3 - q1), repeats, used, reading, is_busy(reading, used))


def sampler_latency(sampler: GraspSampler, observation: ObjectObservation, n: int, T: int,
                    warmup: int = 10, repeats: int = 20, threads: int | None = None) -> LatencyStats:
    """The paper's latency: one call that turns an object into n grasps (the encoder once, then
    T steps), median after warm-up calls, under the sampler's declared `grad_mode()` (the mode
    the sweep samples in), with torch pinned to `threads` (see `measure_latency`)."""
    with sampler.grad_mode():
        return measure_latency(lambda: sampler.sample(sampler.encode(observation), n=n, T=T, seed=0),
                               warmup=warmup, repeats=repeats, threads=threads)


_FLIP_Z3 = np.diag([-1.0, -1.0, 1.0])  # the gripper flip, on rotations
CENTRE_DEPTH = 0.10  # m along the approach axis, between the fingers


def _centres(poses: np.ndarray) -> np.ndarray:
    return poses[:, :3, 3] + CENTRE_DEPTH * poses[:, :3, 2]


def nearest_positive_errors(poses: np.ndarray, positives: np.ndarray, max_deg: float = 20.0,
                            max_m: float = 0.02) -> dict[str, float]:  # fmt: skip
    """Nearest-positive errors of sampled grasps.

    Args:
        poses: (n, 4, 4) samples; positives: (m, 4, 4) successful grasps, same frame.
    Returns:
        rot_deg (mean over samples of the smallest angle to any positive, flip allowed),
        centre_cm (mean smallest centre distance) and within (share of samples with one positive
        within `max_deg` and `max_m` at once).
    """
    R, Rp = poses[:, :3, :3], positives[:, :3, :3]
    cos = []
    for flip in (np.eye(3), _FLIP_Z3):
        trace = np.einsum("nij,mij->nm", R, Rp @ flip)  # tr(R_i^T R_j)
        cos.append(np.clip((trace - 1.0) / 2.0, -1.0, 1.0))
    angle = np.degrees(np.arccos(np.maximum(*cos)))  # (n, m)
    dist = np.linalg.norm(_centres(poses)[:, None] - _centres(positives)[None], axis=-1)
    within = ((angle <= max_deg) & (dist <= max_m)).any(axis=1)
    return {"rot_deg": float(angle.min(1).mean()), "centre_cm": float(100 * dist.min(1).mean()),
            "within": float(within.mean())}  # fmt: skip
