"""A process pool that survives a dead worker, stops at once when asked, and dies with its parent.

`concurrent.futures.ProcessPoolExecutor` falls short of a long benchmark in three ways: one
worker killed (out of memory, a native crash) breaks the whole pool and fails every queued
task; leaving its `with` block on Ctrl-C first runs every queued task; and its workers outlive a
parent killed with SIGKILL. `WorkerPool` hands each worker one task at a time, so it knows
which task a dead worker held: that task alone fails (`WorkerCrashedError`), the worker is
replaced, and the rest go on. `terminate()` kills the workers now. Every worker polls its
parent's pid and exits when the parent is gone, whatever killed it.

Workers are spawned (pybullet and forked parents do not mix) and ignore SIGINT: a Ctrl-C in a
terminal reaches the whole process group, and the parent decides what stops.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import threading
import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import CancelledError, Future
from multiprocessing.connection import Connection, wait
from typing import Any, Self

from grasp_bench.sim.errors import WorkerCrashedError

__all__ = ["WorkerCrashedError", "WorkerPool", "exit_with_parent"]

_PARENT_POLL_S = 0.5
_READY = "ready"


def exit_with_parent(parent_pid: int, poll_s: float = _PARENT_POLL_S,
                     on_orphan: Callable[[], None] | None = None) -> None:  # fmt: skip
    """Start a daemon thread that ends this process as soon as `parent_pid` is no longer its parent.

    Polling `os.getppid()` works on every POSIX system and for any parent thread (unlike
    `PR_SET_PDEATHSIG`, which fires when the spawning *thread* exits).

    Args:
        on_orphan: how to end it (default: at once, `os._exit(1)`); e.g. a SIGTERM to itself,
            for a process that saves its work when interrupted.
    """

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(poll_s)
        if on_orphan is None:
            os._exit(1)
        on_orphan()

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def _worker_main(conn: Connection, parent_pid: int, initializer: Callable[..., Any] | None,
                 initargs: tuple[Any, ...]) -> None:
    """Worker loop: run the initializer, say ready, then run one task per message until None.

    An initializer error is kept and raised by every task, so it reaches the caller as the
    task's exception (one line in the CLI) instead of a log line and a broken pool.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    exit_with_parent(parent_pid)
    init_error: BaseException | None = None
    if initializer is not None:
        try:
            initializer(*initargs)
        except Exception as exc:  # noqa: BLE001 - forwarded to the caller with every task
            init_error = exc
    conn.send((_READY, None))
    while True:
        try:
            message = conn.recv()
        except (EOFError, OSError):  # the parent is gone
            return
        if message is None:
            return
        fn, args = message
        try:
            if init_error is not None:
                raise init_error
            reply = ("ok", fn(*args))
        except Exception as exc:  # noqa: BLE001 - the caller's future gets it
            reply = ("error", exc)
        try:
            conn.send(reply)
        except Exception as exc:  # noqa: BLE001 - an unpicklable result or exception
            conn.send(("error", RuntimeError(f"{type(exc).__name__}: {exc} (sending {reply[0]})")))


class _Worker:
    def __init__(self, context: Any, initializer: Callable[..., Any] | None,
                 initargs: tuple[Any, ...]) -> None:
        self.conn, child = context.Pipe()
        self.process = context.Process(target=_worker_main, daemon=True,
                                       args=(child, os.getpid(), initializer, initargs))
        self.process.start()
        child.close()
        self.ready = False
        self.task: _Task | None = None


class _Task:
    def __init__(self, fn: Callable[..., Any], args: tuple[Any, ...]) -> None:
        self.fn, self.args, self.future = fn, args, Future()


class WorkerPool:
    """`workers` spawned processes running tasks one at a time each; futures in submission order.

    Args:
        workers: number of processes (>= 1); they start at the first `submit`.
        initializer: run once in each worker with `initargs` (module-level, picklable).
    Use as a context manager: a normal exit waits for every task, an exception (Ctrl-C
    included) terminates the workers at once and cancels what is queued.
    """

    def __init__(self, workers: int, initializer: Callable[..., Any] | None = None,
                 initargs: tuple[Any, ...] = ()) -> None:
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.workers = workers
        self._context = multiprocessing.get_context("spawn")
        self._initializer, self._initargs = initializer, initargs
        self._lock = threading.Lock()
        self._queue: deque[_Task] = deque()
        self._pool: list[_Worker] = []
        self._wake_r, self._wake_w = self._context.Pipe(duplex=False)
        self._thread: threading.Thread | None = None
        self._stopping = False
        self._start_error: str | None = None

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, *exc: object) -> None:
        if exc_type is None:
            self.close()
        else:
            self.terminate()

    # -- public -------------------------------------------------------------------------------
    def submit(self, fn: Callable[..., Any], *args: Any) -> Future:
        """Queue `fn(*args)` for a worker; `fn` must be importable by module path."""
        task = _Task(fn, args)
        with self._lock:
            if self._stopping:
                raise RuntimeError("submit after the pool was closed")
            if self._start_error is not None:
                task.future.set_exception(WorkerCrashedError(self._start_error))
                return task.future
            self._queue.append(task)
            if self._thread is None:
                self._pool = [self._spawn() for _ in range(self.workers)]
                self._thread = threading.Thread(target=self._run, name="worker-pool", daemon=True)
                self._thread.start()
        self._wake_w.send(None)
        return task.future

    def close(self) -> None:
        """Wait for every submitted task, then stop the workers."""
        with self._lock:
            futures = [t.future for t in self._queue] + [w.task.future for w in self._pool if w.task]
        try:
            for future in futures:
                try:
                    future.exception()
                except CancelledError:
                    pass
        except BaseException:  # Ctrl-C while waiting: stop now
            self.terminate()
            raise
        self._stop(kill=False)

    def terminate(self) -> None:
        """Kill the workers now; queued and running tasks are cancelled."""
        self._stop(kill=True)

    # -- internals ----------------------------------------------------------------------------
    def _spawn(self) -> _Worker:
        return _Worker(self._context, self._initializer, self._initargs)

    def _stop(self, kill: bool) -> None:
        with self._lock:
            if self._stopping:
                return
            self._stopping = True
            pending = list(self._queue) + [w.task for w in self._pool if w.task]
            self._queue.clear()
            workers = list(self._pool)
        if self._thread is not None:
            self._wake_w.send(None)
            self._thread.join()
        for w in workers:
            if kill or not w.ready:  # a worker still starting holds no task: no need to wait for it
                w.process.terminate()
            else:
                try:
                    w.conn.send(None)
                except OSError:
                    pass
        for w in workers:
            w.process.join(timeout=5 if not kill else 2)
            if w.process.is_alive():
                w.process.kill()
                w.process.join()
            w.conn.close()
        for task in pending:  # a running future cannot be cancelled: it raises CancelledError
            if not task.future.cancel() and not task.future.done():
                task.future.set_exception(CancelledError("the worker pool was terminated"))
        self._wake_r.close()
        self._wake_w.close()

    def _run(self) -> None:
        """Pump thread: collect results, replace dead workers, hand queued tasks to idle ones."""
        try:
            self._pump()
        except BaseException as exc:  # a bug here must not leave callers waiting forever
            with self._lock:
                tasks = list(self._queue) + [w.task for w in self._pool if w.task]
                self._queue.clear()
            for task in tasks:
                if not task.future.done():
                    task.future.set_exception(RuntimeError(f"worker pool failed: {exc!r}"))
            raise

    def _pump(self) -> None:
        while True:
            with self._lock:
                if self._stopping:
                    return
                waitables = [self._wake_r] + [w.conn for w in self._pool]
                waitables += [w.process.sentinel for w in self._pool]
            ready = set(wait(waitables))
            with self._lock:
                if self._stopping:
                    return
                if self._wake_r in ready:
                    while self._wake_r.poll():
                        self._wake_r.recv()
                for w in list(self._pool):
                    if w.conn in ready and self._receive(w):
                        continue
                    if w.conn in ready or w.process.sentinel in ready:
                        self._replace(w)  # its pipe closed or it exited: it is dying
                self._dispatch()

    def _receive(self, w: _Worker) -> bool:
        """Read one message from `w`; False when the worker is gone (its pipe closed)."""
        try:
            status, value = w.conn.recv()
        except (EOFError, OSError):
            return False
        if status == _READY:
            w.ready = True
        elif w.task is not None:
            task, w.task = w.task, None
            if task.future.cancelled():
                pass  # cancelled by the caller while it ran
            elif status == "ok":
                task.future.set_result(value)
            else:
                task.future.set_exception(value)
        return True

    def _replace(self, w: _Worker) -> None:
        """A worker died: fail the task it held, start another worker (not if it died starting)."""
        w.process.join()
        code = w.process.exitcode
        how = f"killed by signal {-code}" if code is not None and code < 0 else f"exit code {code}"
        self._pool.remove(w)
        w.conn.close()
        if w.task is not None:
            w.task.future.set_exception(
                WorkerCrashedError(f"a worker process died ({how}) while running this task")
            )
        if w.ready:
            self._pool.append(self._spawn())
        elif not self._pool:
            # Every worker died before it could take a task: the start itself fails; say so
            # once for every queued task instead of respawning forever.
            self._start_error = f"worker processes died while starting ({how})"
            for task in self._queue:
                task.future.set_exception(WorkerCrashedError(self._start_error))
            self._queue.clear()

    def _dispatch(self) -> None:
        for w in self._pool:
            if not self._queue:
                return
            if not w.ready or w.task is not None:
                continue
            task = self._queue.popleft()
            if task.future.cancelled():
                continue
            try:
                w.conn.send((task.fn, task.args))
            except (OSError, ValueError):  # died meanwhile: the sentinel reports it next round
                self._queue.appendleft(task)
                continue
            w.task = task
            task.future.set_running_or_notify_cancel()
