"""The CPU numerics pin: which variables it sets, when it stands back, what it refuses."""

from __future__ import annotations

import platform
import sys

import pytest

from grasp_bench.bench.core.numerics import GLIBC_MASK, PINNED_ENV, numerics_mode, pin_cpu_numerics

x86 = pytest.mark.skipif(platform.machine().lower() not in ("x86_64", "amd64"), reason="x86-64 kernels")


@x86
def test_the_pin_overrides_a_users_kernel_choice():
    env = {"ATEN_CPU_CAPABILITY": "avx512", "MKL_CBWR": "AUTO", "PATH": "/bin"}
    assert pin_cpu_numerics(env)
    assert {k: env[k] for k in PINNED_ENV} == PINNED_ENV and env["PATH"] == "/bin"


@x86
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's tunables")
def test_the_pin_keeps_other_glibc_tunables_and_replaces_a_users_cpu_mask():
    env = {"GLIBC_TUNABLES": "glibc.malloc.check=0:glibc.cpu.hwcaps=-AVX2"}
    assert pin_cpu_numerics(env)
    assert env["GLIBC_TUNABLES"] == f"glibc.malloc.check=0:{GLIBC_MASK}"
    pin_cpu_numerics(env)  # twice: the same
    assert env["GLIBC_TUNABLES"] == f"glibc.malloc.check=0:{GLIBC_MASK}"


def test_native_mode_leaves_the_environment_alone():
    env = {"GRASP_BENCH_NUMERICS": "native", "ATEN_CPU_CAPABILITY": "avx2"}
    assert not pin_cpu_numerics(env)
    assert env == {"GRASP_BENCH_NUMERICS": "native", "ATEN_CPU_CAPABILITY": "avx2"}


@pytest.mark.parametrize("value", ["fast", "PINNED", "0"])
def test_an_unknown_mode_is_refused(value):
    with pytest.raises(ValueError, match="GRASP_BENCH_NUMERICS must be one of pinned, native"):
        numerics_mode({"GRASP_BENCH_NUMERICS": value})


def test_an_empty_mode_is_the_default():
    assert numerics_mode({}) == numerics_mode({"GRASP_BENCH_NUMERICS": ""}) == "pinned"


def test_the_cli_refuses_an_unknown_mode_in_one_line(monkeypatch, capsys):
    from grasp_bench.bench.cli import main

    monkeypatch.setenv("GRASP_BENCH_NUMERICS", "fastest")
    assert main(["methods"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("grasp-bench: error: GRASP_BENCH_NUMERICS must be")
