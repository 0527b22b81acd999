"""Pinning torch's intra-op thread count for a block (training, timing), then restoring it."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import torch

__all__ = ["pinned_threads"]


@contextlib.contextmanager
def pinned_threads(threads: int) -> Iterator[int]:
    """Run the block with `torch.set_num_threads(threads)`; the previous count comes back after.

    A process that trains or times with more threads than it has free cores oversubscribes them
    (latency measured 10x too slow on a busy 2-core machine), so the count is always explicit.
    """
    if threads < 1:
        raise ValueError(f"threads must be >= 1, got {threads}")
    previous = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        yield threads
    finally:
        torch.set_num_threads(previous)
