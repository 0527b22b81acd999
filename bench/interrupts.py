"""SIGTERM handled like Ctrl-C: it raises `Terminated`, a `KeyboardInterrupt`, in the main thread.

So `kill PID` (what a batch scheduler or `timeout` sends) unwinds the same way as Ctrl-C: open
transactions roll back, worker processes are stopped, and the command says it was interrupted.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

__all__ = ["Terminated", "sigterm_as_interrupt"]


class Terminated(KeyboardInterrupt):
    """Raised by the SIGTERM handler of `sigterm_as_interrupt`."""

    signum = signal.SIGTERM


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Within the block, the first SIGTERM raises `Terminated`; a second one kills at once.

    A no-op outside the main thread (Python delivers signals to the main thread only).
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: object) -> None:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)  # cleanup that hangs: kill again to end it
        raise Terminated()

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
