"""SIGTERM and SIGHUP handled like Ctrl-C: they raise `Terminated`, a `KeyboardInterrupt`, in
the main thread.

So `kill PID` (what a batch scheduler or `timeout` sends) and a closed terminal (SIGHUP: the
ssh connection or the terminal window went away) unwind the same way as Ctrl-C: open transactions
roll back, worker processes are stopped, and the command says it was interrupted.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

__all__ = ["HANDLED_SIGNALS", "Terminated", "sigterm_as_interrupt"]

HANDLED_SIGNALS = (signal.SIGTERM, signal.SIGHUP)


class Terminated(KeyboardInterrupt):
    """Raised by the handler of `sigterm_as_interrupt`; `signum` is the signal received."""

    def __init__(self, signum: int = signal.SIGTERM) -> None:
        super().__init__()
        self.signum = signum


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Within the block, the first SIGTERM or SIGHUP raises `Terminated`; a second one kills at once.

    A no-op outside the main thread (Python delivers signals to the main thread only).
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: object) -> None:
        for handled in HANDLED_SIGNALS:  # cleanup that hangs: send a signal again to end it
            signal.signal(handled, signal.SIG_DFL)
        raise Terminated(signum)

    previous = {signum: signal.signal(signum, handler) for signum in HANDLED_SIGNALS}
    try:
        yield
    finally:
        for signum, action in previous.items():
            signal.signal(signum, action)
