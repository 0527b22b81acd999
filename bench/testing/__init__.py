"""The sampler contract a method's tests run (`contract`) and its pytest plugin
(`contract_plugin`, the `pytest11` entry point).

Imports `bench/core/` (and may import `sim/`, `bench/data/`, `bench/runner/`); `methods/api.py`
re-exports the contract.
"""
