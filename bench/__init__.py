"""The harness, in floors that import only downwards: `core/` (Lie-group core, sampler
interface, registry, errors, atomic writes, hashing), `data/` (datasets), `runner/` (sweeps,
store, metrics), `calibration/` and `testing/` (tools and the sampler contract), and on top
`cli/`, the only place that wires methods, the simulator and reports together.
"""
