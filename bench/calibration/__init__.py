"""Tools that measure the simulator and the samplers against outside references: the FleX
agreement package (`flex/`), the placement tolerance and the memorisation check.

Imports `bench/core/`, `sim/`, `bench/data/` and `bench/runner/`; only the CLI imports it.
"""
