"""Exceptions that the CLI turns into one clear line and a non-zero exit.

The base class, `GraspBenchError`, is defined at the package root (`grasp_bench.errors`) so
that the simulator shares it without importing the harness; it is importable from here too.
"""

from grasp_bench.errors import GraspBenchError

__all__ = ["GraspBenchError", "UnknownMethodError", "DuplicateMethodError",
           "CheckpointMissingError", "TorchFileError"]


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
