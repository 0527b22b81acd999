"""Where simulation chunks run: local worker processes, or a Ray cluster for scale.

Both return `concurrent.futures.Future`s, so the sweep loop is the same for either; the
function and its arguments must be picklable and importable by module path in the workers.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import Future
from typing import Any, Protocol

from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.sim.pool import WorkerPool

__all__ = ["Executor", "LocalExecutor", "RayExecutor", "make_executor"]


class Executor(Protocol):
    workers: int

    def submit(self, fn: Callable[..., Any], *args: Any) -> Future: ...

    def shutdown(self, abort: bool = False) -> None:
        """Release the workers: after the submitted tasks, or at once with `abort`."""


class LocalExecutor:
    """`workers` spawned processes on this machine (each owns its own pybullet client).

    A worker that dies fails only the task it held (`WorkerCrashedError`) and is replaced;
    the workers end with this process, even when it is killed with SIGKILL.
    """

    def __init__(self, workers: int | None = None) -> None:
        self.workers = workers or os.cpu_count() or 1
        # spawn, not fork: the parent may hold torch threads and an open SQLite connection.
        self._pool = WorkerPool(self.workers)

    def submit(self, fn: Callable[..., Any], *args: Any) -> Future:
        return self._pool.submit(fn, *args)

    def shutdown(self, abort: bool = False) -> None:
        if abort:
            self._pool.terminate()
        else:
            self._pool.close()


class RayExecutor:
    """Tasks on a Ray cluster (`address`), or on a local one started for this sweep."""

    def __init__(self, address: str | None = None, workers: int | None = None) -> None:
        try:
            import ray
        except ImportError as exc:
            raise GraspBenchError(
                "--backend ray needs Ray: pip install 'grasp-bench[dist]'"
            ) from exc
        self._ray = ray
        self._started_here = not ray.is_initialized()
        if self._started_here:
            kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
            if address:
                kwargs["address"] = address
            else:
                kwargs["num_cpus"] = workers or os.cpu_count() or 1
            ray.init(**kwargs)
        self.workers = int(ray.cluster_resources().get("CPU", 1))
        self._remote: dict[Callable[..., Any], Any] = {}

    def submit(self, fn: Callable[..., Any], *args: Any) -> Future:
        remote = self._remote.setdefault(fn, self._ray.remote(fn))
        return remote.remote(*args).future()

    def shutdown(self, abort: bool = False) -> None:
        if self._started_here:
            self._ray.shutdown()


def make_executor(backend: str, workers: int | None = None, address: str | None = None) -> Executor:
    """The executor for `--backend local|ray`."""
    if backend == "local":
        return LocalExecutor(workers)
    if backend == "ray":
        return RayExecutor(address, workers)
    raise GraspBenchError(f"unknown backend {backend!r} (choose local or ray)")
