"""The project's base error, below every room: the simulator, the harness and the methods raise
subclasses of it, and the CLI turns any of them into one line and a non-zero exit.

It lives at the package root (standard library only) so that `sim/` can raise it without
importing `bench/`; `grasp_bench.bench.errors` adds the harness's own subclasses.
"""

__all__ = ["GraspBenchError"]


class GraspBenchError(Exception):
    """An error caused by the user's input or environment (bad file, unknown name, ...).

    The CLI prints its message on one line without a traceback (unless `--debug`).
    """
