"""Where torch work runs: the `--device cpu|cuda|auto` option of sampling and training commands.

Every learned method takes the device in `GraspSampler.load(checkpoint, device)` and the shared
trainer in `TrainOptions.device`; this module turns what a user typed into a device string this
machine really has, so that a wrong choice fails at once, in one line, not inside a network.
`auto` picks the first CUDA device when torch sees one and the CPU otherwise (this project's
CPU wheel never sees one).
"""

from __future__ import annotations

import argparse
import re

from grasp_bench.bench.core.errors import GraspBenchError

__all__ = ["DEVICE_HELP", "add_device_argument", "resolve_device", "synchronize"]

DEVICE_HELP = "cpu, cuda, cuda:N or auto (CUDA when torch sees a GPU, else the CPU; default: cpu)"
_CUDA = re.compile(r"cuda(?::(\d+))?")


def resolve_device(spec: str) -> str:
    """The torch device string for `spec` ("cpu", "cuda", "cuda:N" or "auto").

    Raises:
        GraspBenchError: an unknown spelling, or CUDA asked for where torch sees no GPU (or not
            that many).
    """
    import torch

    text = str(spec).strip().lower()
    if text == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if text == "cpu":
        return "cpu"
    match = _CUDA.fullmatch(text)
    if match is None:
        raise GraspBenchError(f"--device must be cpu, cuda, cuda:N or auto, got {spec!r}")
    if not torch.cuda.is_available():
        build = f"CUDA {torch.version.cuda}" if torch.version.cuda else "a CPU-only build"
        raise GraspBenchError(f"--device {text}: torch {torch.__version__} ({build}) sees no CUDA "
                              "device; use --device cpu or auto")  # fmt: skip
    index = int(match.group(1) or 0)
    if index >= torch.cuda.device_count():
        raise GraspBenchError(f"--device {text}: torch sees {torch.cuda.device_count()} CUDA device(s)")
    return text


def add_device_argument(parser: argparse.ArgumentParser) -> None:
    """Add `--device` (kept as typed; commands call `resolve_device` on it)."""
    parser.add_argument("--device", default="cpu", help=f"torch device: {DEVICE_HELP}")


def synchronize() -> None:
    """Wait for queued CUDA work (a no-op unless CUDA is in use), so that a timer measures it."""
    import torch

    if torch.cuda.is_initialized():  # a flag: cheap inside timing loops, False on the CPU wheel
        torch.cuda.synchronize()
