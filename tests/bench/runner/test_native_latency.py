"""Latency timed in a child process under the CPU's own kernels (`bench.runner.native_latency`)."""

from __future__ import annotations

import platform

import numpy as np
import pytest

from grasp_bench.bench.core.numerics import GLIBC_MASK, MODE_VARIABLE, PINNED_ENV, pin_cpu_numerics
from grasp_bench.bench.runner.metrics import LatencyStats
from grasp_bench.bench.runner.native_latency import LatencyRequest, native_environment, time_natively


def test_the_native_environment_drops_the_pin_and_keeps_the_rest():
    pinned = {**PINNED_ENV, "GLIBC_TUNABLES": f"glibc.malloc.check=1:{GLIBC_MASK}", "PATH": "/bin",
              MODE_VARIABLE: "pinned"}
    env = native_environment(pinned)
    assert not set(PINNED_ENV) & set(env)
    assert env == {"GLIBC_TUNABLES": "glibc.malloc.check=1", "PATH": "/bin", MODE_VARIABLE: "native"}
    assert "GLIBC_TUNABLES" not in native_environment({"GLIBC_TUNABLES": GLIBC_MASK})


@pytest.mark.skipif(platform.machine().lower() not in ("x86_64", "amd64"), reason="the pin is x86-64's")
def test_the_native_environment_is_the_one_the_pin_was_given():
    """A user's own OPENBLAS_CORETYPE (or glibc tunable) comes back, not the pin's and not none."""
    given = {"OPENBLAS_CORETYPE": "Haswell", "GLIBC_TUNABLES": "glibc.malloc.check=1", "PATH": "/bin"}
    pinned = dict(given)
    assert pin_cpu_numerics(pinned)
    assert pinned["OPENBLAS_CORETYPE"] == PINNED_ENV["OPENBLAS_CORETYPE"]
    again = dict(pinned)
    pin_cpu_numerics(again)  # the restart under the glibc mask pins once more
    assert native_environment(again) == {**given, MODE_VARIABLE: "native"}


def test_each_request_gets_its_latency_or_its_error():
    cloud = np.random.default_rng(0).normal(scale=0.05, size=(64, 3)).astype(np.float32)
    requests = [LatencyRequest("prior", None, 1, 8, "ball", cloud),
                LatencyRequest("no-such-method", None, 1, 8, "ball", cloud)]
    timed, failed = time_natively(requests, "cpu", warmup=1, repeats=3, threads=1)
    assert isinstance(timed, LatencyStats) and timed.median_ms > 0 and timed.repeats == 3 and timed.torch_threads == 1
    assert isinstance(failed, str) and "no-such-method" in failed
    assert time_natively([], "cpu", warmup=1, repeats=1, threads=1) == []
