"""pytest plugin (entry point `pytest11`): the `grasp_bench_contract` fixture for method packages."""

from __future__ import annotations

import pytest


@pytest.fixture
def grasp_bench_contract():
    """A callable running every sampler contract check on a class or registered method name."""
    from grasp_bench.bench.testing.contract import run_contract

    return run_contract
