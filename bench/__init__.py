"""The harness: Lie-group core, sampler interface and registry, data, metrics, sweeps, CLI.

`bench` is the only room that wires methods, the simulator and reports together.
"""
