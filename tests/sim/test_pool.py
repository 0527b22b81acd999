"""WorkerPool: a dead worker fails only its task, initializer errors reach the caller, prompt stop."""

import operator
import os
import time
from concurrent.futures import CancelledError

import pytest

from grasp_bench.sim.errors import WorkerCrashedError
from grasp_bench.sim.pool import WorkerPool


def test_a_dead_worker_fails_only_its_task_and_is_replaced():
    with WorkerPool(2) as pool:
        slow = [pool.submit(time.sleep, 0.3) for _ in range(3)]
        crash = pool.submit(os.abort)
        after = [pool.submit(operator.add, i, 1) for i in range(4)]
        with pytest.raises(WorkerCrashedError, match="signal 6"):
            crash.result(timeout=60)
        assert [f.result(timeout=60) for f in after] == [1, 2, 3, 4]
        assert all(f.result(timeout=60) is None for f in slow)


def test_an_initializer_error_is_raised_by_every_task():
    with WorkerPool(2, operator.truediv, (1, 0)) as pool:
        futures = [pool.submit(operator.add, 1, 1) for _ in range(3)]
        for f in futures:
            with pytest.raises(ZeroDivisionError):
                f.result(timeout=60)


def test_terminate_stops_at_once_and_cancels_the_queue():
    pool = WorkerPool(2)
    futures = [pool.submit(time.sleep, 30) for _ in range(6)]
    while sum(f.running() for f in futures) < 2:
        time.sleep(0.05)
    pids = [w.process.pid for w in pool._pool]
    start = time.perf_counter()
    pool.terminate()
    assert time.perf_counter() - start < 5
    for f in futures:
        with pytest.raises(CancelledError):
            f.result(timeout=0)
    for pid in pids:
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)
