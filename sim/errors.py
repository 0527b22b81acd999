"""Errors raised by the simulator for bad user input: the simulator's own subclasses of the
project's one base error (`grasp_bench.bench.core.errors`)."""

from grasp_bench.bench.core.errors import GraspBenchError


class InvalidMeshError(GraspBenchError):
    """A mesh the simulator cannot use (empty, NaN vertices, zero volume, absurd size)."""


class InvalidGraspsError(GraspBenchError):
    """A grasp array of the wrong shape or type (single bad poses get an `invalid_pose` verdict)."""


class SimConfigError(GraspBenchError, ValueError):
    """A `SimConfig` field outside its allowed range or choices."""


class WorkerCrashedError(GraspBenchError):
    """A worker process died (killed, out of memory, a native crash) while it held a task."""
