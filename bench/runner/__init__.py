"""The sweep runner: planning and driving a sweep, the results store, executors, locks,
interrupts, the machine-load monitor, latency, metrics, orientations and benchmark objects.

Imports `bench/core/`, `sim/` and `bench/data/`; nothing above.
"""
