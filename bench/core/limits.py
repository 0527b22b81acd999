"""Ceilings on the sizes the commands accept, checked when the arguments are parsed.

Sizes beyond them would run for hours and then die of memory with an allocator's error, so they
are refused at once with one line that states the ceiling and what it costs.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

__all__ = ["MAX_PREDICT_GRASPS", "MAX_SWEEP_GRASPS", "bounded_int", "positive_int"]

# A sweep job's EMD is an exact transport between its grasps and as many positives: memory and
# time grow with the square of the count (1000 grasps: about 0.6 GB and 2 s per job; 2000:
# 2.1 GB and 11 s), ten times the published protocol's 100.
MAX_SWEEP_GRASPS = 1_000
# `predict` samples its grasps in one batch: GraspMF at its native T needs about 60 KB a grasp
# (10 000: 0.9 GB and 9 s on one core).
MAX_PREDICT_GRASPS = 10_000


def bounded_int(high: int, why: str) -> Callable[[str], int]:
    """An argparse `type` for an integer of at most `high`; `why` explains the ceiling (the
    command checks the lower bound itself, with the rest of its arguments)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value > high:
            raise argparse.ArgumentTypeError(f"at most {high} ({why}), got {value}")
        return value

    return parse


def positive_int(text: str) -> int:
    """An argparse `type` for a count, a budget or a number of workers: an integer >= 1, so that
    zero and negative values are refused by name when the arguments are parsed, before any work."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {value}")
    return value
