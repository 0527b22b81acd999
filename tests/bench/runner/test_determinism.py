"""A job's trials depend on its key alone: the CPU numerics pin, and `report --compare` holding it.

The sweeps run as a user runs them, through the CLI in fresh processes, each under environment
variables that make torch choose other CPU kernels (ATen's vector level, MKL's instruction set,
the thread count) as another CPU would, and with another worker count.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from grasp_bench.bench.core.numerics import PINNED_ENV, PINNED_KEY, numerics_key, numerics_record
from grasp_bench.reports.compare import compare_stores

pytestmark = pytest.mark.skipif(numerics_record()["machine"].lower() not in ("x86_64", "amd64"),
                                reason="the pin names x86-64 kernels")

# What another CPU would make torch choose, as far as one machine can show it.
# (glibc: a CPU without FMA or AVX2 gets other libm variants, which the simulator calls.)
OTHER_CPU = {"ATEN_CPU_CAPABILITY": "default", "MKL_ENABLE_INSTRUCTIONS": "SSE4_2", "OMP_NUM_THREADS": "1",
             "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA", "OPENBLAS_CORETYPE": "Sandybridge",
             "NPY_DISABLE_CPU_FEATURES": "X86_V3"}
THIS_CPU = {"OMP_NUM_THREADS": "2"}


def _sweep(tiny_data: Path, out: Path, workers: int, **env: str) -> subprocess.CompletedProcess:
    argv = [sys.executable, "-m", "grasp_bench.bench", "sweep", "--methods", "graspmf", "--T", "1",
            "--split", "ood", "--grasps", "12", "--workers", str(workers), "--data", str(tiny_data),
            "--out", str(out), "--latency-repeats", "1", "--no-progress"]
    clean = {k: v for k, v in os.environ.items()
             if k not in ("ATEN_CPU_CAPABILITY", "MKL_CBWR", "MKL_ENABLE_INSTRUCTIONS", "GRASP_BENCH_NUMERICS",
                          "GLIBC_TUNABLES", "OPENBLAS_CORETYPE", "NPY_DISABLE_CPU_FEATURES")}
    done = subprocess.run(argv, env={**clean, "TQDM_DISABLE": "1", **env}, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    return done


@pytest.fixture(scope="module")
def stores(tiny_data, tmp_path_factory) -> dict[str, Path]:
    """The same sweep three times: pinned on this CPU's kernels (2 workers), pinned on another
    CPU's (1 worker), and unpinned on the other CPU's kernels."""
    root = tmp_path_factory.mktemp("determinism")
    _sweep(tiny_data, root / "pinned-here", 2, **THIS_CPU)
    _sweep(tiny_data, root / "pinned-other", 1, **OTHER_CPU)
    _sweep(tiny_data, root / "native-other", 1, **OTHER_CPU, GRASP_BENCH_NUMERICS="native")
    return {name: root / name for name in ("pinned-here", "pinned-other", "native-other")}


def test_pinned_sweeps_on_other_kernels_and_workers_are_identical(stores):
    comparison = compare_stores(stores["pinned-here"], stores["pinned-other"])
    assert comparison.common == 2 and comparison.rekeyed == 0  # T = 1 and the native T = 5
    assert comparison.identical, comparison.lines()


def test_the_unpinned_kernels_change_the_poses(stores):
    """The check above can fail: without the pin, the other kernels round the poses otherwise
    (and the jobs are keyed to that CPU)."""
    comparison = compare_stores(stores["pinned-here"], stores["native-other"])
    assert comparison.rekeyed == comparison.common == 2
    assert any(d.poses for d in comparison.differing) and not comparison.identical


def test_report_compare_exit_status_and_lines(stores):
    def compare(a: str, b: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "grasp_bench.bench", "report", "--compare",
                               str(stores[a]), str(stores[b])], capture_output=True, text=True, timeout=120)

    same = compare("pinned-here", "pinned-other")
    assert same.returncode == 0 and same.stdout.strip().endswith("identical")
    assert "machines: the same" in same.stdout and "jobs whose trials differ: 0 of 2" in same.stdout
    moved = compare("pinned-here", "native-other")
    assert moved.returncode == 1 and moved.stdout.strip().endswith("differ")
    assert "machines differ" in moved.stdout and "largest pose difference" in moved.stdout


def test_the_run_record_holds_the_numerics(stores):
    from grasp_bench.bench.runner.store import ResultsStore

    import json

    with ResultsStore(stores["pinned-other"] / "results.sqlite", readonly=True) as store:
        record = json.loads(store.frame("runs").config.iloc[0])["numerics"]
    assert record["cpu_capability"] == "DEFAULT" and record["mode"] == "pinned"
    assert record["glibc_masked"] is (True if sys.platform.startswith("linux") else None)
    assert {"cpu", "blas", "mkl", "mkl_branch", "torch", "torch_git"} <= set(record)
    if record["blas"] == "mkl":
        assert record["mkl_branch"] == "COMPATIBLE" and record["mkl_strict"]


def test_a_process_without_the_pin_keys_its_jobs_to_its_cpu():
    record = {**numerics_record(), "cpu_capability": "AVX2", "mkl_branch": "AUTO", "mkl_strict": False}
    assert numerics_key(record).startswith("native:") and "AVX2" in numerics_key(record)
    pinned = {**record, "cpu_capability": "DEFAULT", "mkl_branch": "COMPATIBLE", "mkl_strict": True,
              "glibc_masked": True, "env": {**record["env"], **PINNED_ENV}}
    assert numerics_key(pinned) == PINNED_KEY
    assert numerics_key({**pinned, "mkl_strict": False}) != PINNED_KEY  # STRICT: any thread count
    assert numerics_key({**pinned, "glibc_masked": False}) != PINNED_KEY  # libm chosen by the CPU
    assert numerics_key({**pinned, "glibc_masked": None}) == PINNED_KEY  # no glibc (not Linux)
    for numpy_choice in ("OPENBLAS_CORETYPE", "NPY_DISABLE_CPU_FEATURES"):  # numpy's kernels too
        assert numerics_key({**pinned, "env": {**pinned["env"], numpy_choice: None}}) != PINNED_KEY


def test_a_pinned_sweep_times_its_latency_under_the_cpus_own_kernels(stores):
    """The pinned sweeps' latency was timed in the unpinned child (`bench.runner.native_latency`):
    every job has one, with the thread count asked for."""
    from grasp_bench.bench.runner.store import ResultsStore

    with ResultsStore(stores["pinned-here"] / "results.sqlite", readonly=True) as store:
        samples = store.frame("samples")
    assert len(samples) == 2 and samples.latency_ms.notna().all() and (samples.latency_ms > 0).all()
    assert (samples.torch_threads == 1).all()
