"""Latency timed under torch's own CPU kernels, in a child process, for a pinned sweep.

A pinned sweep (`bench.core.numerics`) samples with baseline kernels so that its trials are the
same on every CPU; those kernels cost up to a few times the CPU's own (docs/determinism.md). A
latency is a property of the machine, not of the result, and the benchmark reports what a user's
deployment would wait for, so the sweep times each (method, T) in one child process started
without the pin (`GRASP_BENCH_NUMERICS=native`, no glibc mask): the same sampler, checkpoint,
observation, grasps, warm-ups, repeats and threads, under the kernels torch picks on this CPU.

The request travels as a folder: `request.json` (methods, checkpoints, budgets, timing, filter
settings) and `clouds.npz` (the observations' arrays, read with `allow_pickle=False`); the child
writes `latency.json`, one entry per request, a latency or the error that stopped it.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.core.numerics import GLIBC_MASK, MODE_VARIABLE, PINNED_ENV, UNPINNED_VARIABLE, unpinned_environment
from grasp_bench.bench.runner.machine_load import LoadReading
from grasp_bench.bench.runner.metrics import LatencyStats

__all__ = ["LatencyRequest", "KERNELS", "native_environment", "rerun_natively", "run_under_kernels", "time_natively"]

# What `--kernels` of `train` and `bench train-step` chooses between.
KERNELS = ("native", "pinned")


@dataclass(frozen=True)
class LatencyRequest:
    """One latency to time: `method` (a registered name) from `checkpoint` on `cloud` (N, 3).

    `cloud_filter` holds a `sim.cloud_filter.CloudFilter`'s fields for a filtered row (the call
    then draws `oversample` x n grasps and filters them), None for a raw one.
    """

    method: str
    checkpoint: str | None
    T: int
    n: int
    object_id: str
    cloud: np.ndarray
    reference_grasps: np.ndarray | None = None
    cloud_filter: dict[str, Any] | None = None
    oversample: int = 1


def native_environment(environ: dict[str, str] | None = None) -> dict[str, str]:
    """`environ` (default: this process's) without the pin, `GRASP_BENCH_NUMERICS=native`: the
    values the pin replaced put back where the pin recorded them (`UNPINNED_VARIABLE`), else its
    variables and glibc mask removed."""
    environ = dict(os.environ if environ is None else environ)
    if UNPINNED_VARIABLE in environ:
        env = unpinned_environment(environ)
    else:
        env = {k: v for k, v in environ.items() if k not in PINNED_ENV}
        tunables = [t for t in env.pop("GLIBC_TUNABLES", "").split(":") if t and t != GLIBC_MASK]
        if tunables:
            env["GLIBC_TUNABLES"] = ":".join(tunables)
    env[MODE_VARIABLE] = "native"
    return env


def rerun_natively() -> int:
    """Run this process's own `grasp-bench` command again under torch's own kernels and return
    its exit status (the pin is decided before the command line is read, so a command that
    must not run pinned starts itself again)."""
    return subprocess.run([sys.executable, "-m", "grasp_bench.bench", *sys.argv[1:]],
                          env=native_environment()).returncode


def run_under_kernels(kernels: str, doing: str) -> int | None:
    """Where this process runs other kernels than `kernels` asks for, run its command again
    under them and return that exit status; None where it runs them already.

    `native` restarts a pinned process natively (`rerun_natively`); `pinned` cannot be reached
    from a process that started without the pin, so that is refused, `doing` naming the work.

    Raises:
        GraspBenchError: `pinned` in an unpinned process.
    """
    from grasp_bench.bench.core.numerics import pinned_in_effect

    if kernels not in KERNELS:
        raise GraspBenchError(f"unknown kernels {kernels!r} (one of {', '.join(KERNELS)})")
    pinned = pinned_in_effect()
    if kernels == "pinned" and not pinned:
        raise GraspBenchError(f"--kernels pinned {doing} under the numerics pin, which this process runs without "
                              "(unset GRASP_BENCH_NUMERICS=native and run grasp-bench as a command)")
    if kernels == "native" and pinned:
        return rerun_natively()  # the pin is chosen when the process starts
    return None


def time_natively(requests: list[LatencyRequest], device: str, warmup: int, repeats: int,
                  threads: int | None) -> list[LatencyStats | str]:
    """Each request's latency, timed in one child process under torch's own kernels: a
    `LatencyStats`, or the one-line error that stopped that request (the others still run).

    Raises:
        GraspBenchError: the child process itself failed (its last line of output says why).
    """
    if not requests:
        return []
    with tempfile.TemporaryDirectory(prefix="grasp-bench-latency-") as tmp:
        folder = Path(tmp)
        arrays: dict[str, np.ndarray] = {}
        entries = []
        for i, r in enumerate(requests):
            arrays[f"cloud_{i}"] = np.asarray(r.cloud, dtype=np.float32)
            if r.reference_grasps is not None:
                arrays[f"reference_{i}"] = np.asarray(r.reference_grasps, dtype=np.float64)
            entries.append({"method": r.method, "checkpoint": r.checkpoint, "T": r.T, "n": r.n,
                            "object_id": r.object_id, "cloud_filter": r.cloud_filter, "oversample": r.oversample})
        np.savez(folder / "clouds.npz", **arrays)
        (folder / "request.json").write_text(json.dumps({"device": device, "warmup": warmup, "repeats": repeats,
                                                         "threads": threads, "requests": entries}))
        done = subprocess.run([sys.executable, "-m", __name__, str(folder)], env=native_environment(),
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        out = folder / "latency.json"
        if done.returncode != 0 or not out.exists():
            last = (done.stderr.strip().splitlines() or [f"exit status {done.returncode}"])[-1]
            raise GraspBenchError(f"timing under the CPU's own kernels failed: {last}")
        return [_stats(entry) for entry in json.loads(out.read_text())]


def _stats(entry: dict[str, Any]) -> LatencyStats | str:
    if "error" in entry:
        return entry["error"]
    load = LoadReading(**entry["load"]) if entry.get("load") else None
    return LatencyStats(entry["median_ms"], entry["iqr_ms"], entry["repeats"], entry["torch_threads"], load,
                        entry["busy"])


def _time_requests(folder: Path) -> None:
    """The child: time every request of `folder` and write `latency.json`."""
    from grasp_bench.bench.core import registry
    from grasp_bench.bench.core.interface import ObjectObservation
    from grasp_bench.bench.runner.filtering import row_latency
    from grasp_bench.sim.cloud_filter import CloudFilter

    spec = json.loads((folder / "request.json").read_text())
    timing = {"warmup": spec["warmup"], "repeats": spec["repeats"], "threads": spec["threads"]}
    samplers: dict[tuple[str, str | None], Any] = {}
    results: list[dict[str, Any]] = []
    with np.load(folder / "clouds.npz", allow_pickle=False) as arrays:
        for i, r in enumerate(spec["requests"]):
            try:
                key = (r["method"], r["checkpoint"])
                if key not in samplers:
                    cls = registry.load_class(r["method"])
                    samplers[key] = cls.load(Path(r["checkpoint"]) if r["checkpoint"] else None,
                                             device=spec["device"])
                reference = arrays[f"reference_{i}"] if f"reference_{i}" in arrays.files else None
                observation = ObjectObservation(r["object_id"], arrays[f"cloud_{i}"], reference)
                fields = r["cloud_filter"]
                check = None if fields is None else CloudFilter(**{**fields, "checks": tuple(fields["checks"])})
                stats = row_latency(samplers[key], observation, r["n"], r["T"], check, r["oversample"], **timing)
            except Exception as exc:  # noqa: BLE001 - reported per request; the sweep re-times it later
                results.append({"error": str(exc) if isinstance(exc, GraspBenchError) else f"{type(exc).__name__}: {exc}"})
                continue
            entry = dataclasses.asdict(stats)
            entry["load"] = dataclasses.asdict(stats.load) if stats.load else None
            results.append(entry)
    (folder / "latency.json").write_text(json.dumps(results))


if __name__ == "__main__":
    _time_requests(Path(sys.argv[1]))
