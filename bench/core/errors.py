"""Exceptions that the CLI turns into one clear line and a non-zero exit: the project's one
errors module.

The simulator, the harness and the methods raise subclasses of `GraspBenchError`, and the CLI
turns any of them into one line and a non-zero exit. It sits in the harness's lowest floor,
`bench/core/` (standard library only), so that `sim/` shares it (`sim/errors.py` adds the
simulator's own subclasses) without importing anything above it.
"""

import difflib
from collections.abc import Iterable

__all__ = ["GraspBenchError", "UnknownMethodError", "DuplicateMethodError",
           "CheckpointMissingError", "TorchFileError", "did_you_mean"]


def did_you_mean(name: str, known: Iterable[str]) -> str:
    """" Did you mean 'x'?" for the known name closest to a mistyped one, else "" (for the end
    of an error's first sentence)."""
    close = difflib.get_close_matches(name, list(known), n=1, cutoff=0.5)
    return f" Did you mean {close[0]!r}?" if close else ""


class GraspBenchError(Exception):
    """An error caused by the user's input or environment (bad file, unknown name, ...).

    The CLI prints its message on one line without a traceback (unless `--debug`).
    """


class UnknownMethodError(GraspBenchError, KeyError):
    """A method name that no installed distribution registers."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


class DuplicateMethodError(GraspBenchError):
    """Two distributions register the same method name."""


class CheckpointMissingError(GraspBenchError):
    """A method that needs trained weights was asked to load without a checkpoint."""


class TorchFileError(GraspBenchError):
    """A checkpoint or training-state file that is missing, corrupt, truncated, of another
    format, or holds objects other than tensors and plain data (never unpickled)."""
