"""Exclusive wall-clock time per phase, for the benchmarks that split a call into its parts
(`bench train-step`, `bench latency --breakdown`): entering a phase pauses the one it interrupts,
so nested phases never count twice."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator
from typing import Any

__all__ = ["PhaseClock"]


class PhaseClock:
    """Exclusive wall-clock time per phase: entering a phase pauses the one it interrupts."""

    def __init__(self) -> None:
        self.totals: dict[str, float] = {}
        self._stack: list[list[Any]] = []  # [phase, started]

    @contextlib.contextmanager
    def phase(self, name: str) -> Iterator[None]:
        now = time.perf_counter()
        if self._stack:
            outer = self._stack[-1]
            self.totals[outer[0]] = self.totals.get(outer[0], 0.0) + now - outer[1]
        self._stack.append([name, now])
        try:
            yield
        finally:
            now = time.perf_counter()
            self.totals[name] = self.totals.get(name, 0.0) + now - self._stack.pop()[1]
            if self._stack:
                self._stack[-1][1] = now  # the outer phase runs again from here

    def reset(self) -> dict[str, float]:
        """The totals so far (seconds), then zero."""
        totals, self.totals = self.totals, {}
        return totals
