"""One set of CPU kernels for every machine, so that a job's trials depend on its key alone.

torch picks its CPU kernels by the processor it runs on: ATen's vectorised kernels by the
instruction set (`default`, `avx2`, `avx512`), MKL's matrix products and LAPACK by vendor and
instruction set. Each choice rounds differently; a pose that differs in its last bits can flip
a simulated verdict, so the same job gave different success rates on different CPUs
(docs/determinism.md). `pin_cpu_numerics` fixes both choices through the environment variables
torch reads when it starts, which is why it must run before torch is imported (the CLI calls it
first thing). `numerics_record` says what the running process actually uses, for the store's
run record.

The pin (`PINNED_ENV`): ATen's `default` kernels and MKL's `COMPATIBLE` branch, the only MKL
branch that MKL accepts on Intel and AMD processors alike; numpy's OpenBLAS on its `Nehalem`
kernel and numpy's ufuncs on their baseline loops. All run on every x86-64 CPU. glibc's
libm also picks its `exp`, `sin`, `pow`, ... by the CPU (FMA, FMA4, AVX2 variants), and the
simulator's physics calls them: `GLIBC_MASK` hides those features from glibc, so every CPU runs
the baseline variants. glibc reads it only when a process starts, so the CLI starts itself
again under it (`restart_pinned`); the simulation workers inherit it. A sweep also samples with
one torch thread (`SAMPLING_THREADS`), whatever the machine's core count.
`GRASP_BENCH_NUMERICS=native` leaves torch's own choices (faster on some CPUs; results then
depend on the CPU, and jobs are keyed apart).
"""

from __future__ import annotations

import ctypes
import json
import os
import platform
import re
import sys
from collections.abc import MutableMapping
from functools import cache
from typing import Any

__all__ = ["MODES", "PINNED_ENV", "PINNED_KEY", "UNPINNED_VARIABLE", "unpinned_environment", "COST_VARIANTS", "GLIBC_MASK", "SAMPLING_THREADS",
           "numerics_mode", "pin_cpu_numerics", "restart_pinned", "numerics_record", "numerics_key",
           "pinned_in_effect"]

MODES = ("pinned", "native")
MODE_VARIABLE = "GRASP_BENCH_NUMERICS"
# What torch reads when it starts: ATen's dispatch level and MKL's conditional numerical
# reproducibility branch (STRICT: also the same bits whatever the thread count).
# numpy's own: OpenBLAS's kernel (a stack of 4x4 products such as the frame map back goes
# through it) and its ufunc loops beyond the x86-64-v2 baseline (numpy 2 names, then numpy 1).
PINNED_ENV = {
    "ATEN_CPU_CAPABILITY": "default",
    "MKL_CBWR": "COMPATIBLE,STRICT",
    "OPENBLAS_CORETYPE": "Nehalem",
    "NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4 AVX512_ICL AVX512_SPR AVX512_SKX AVX512F AVX2 FMA3",
}
# The values the pin replaced (JSON: variable -> the process's own value, or null where it had
# none), so that a command that must run under this machine's own kernels starts its child with
# exactly the environment it was given (a user's own OPENBLAS_CORETYPE, say), not a guess.
UNPINNED_VARIABLE = "GRASP_BENCH_UNPINNED_ENV"
# mkl_cbwr.h: the branch codes `mkl_cbwr_get(MKL_CBWR_BRANCH)` returns.
_MKL_BRANCHES = {0: "OFF", 1: "BRANCH_OFF", 2: "AUTO", 3: "COMPATIBLE", 4: "SSE2", 6: "SSSE3", 7: "SSE4_1",
                 8: "SSE4_2", 9: "AVX", 10: "AVX2", 11: "AVX512_MIC", 12: "AVX512", 13: "AVX512_MIC_E1",
                 14: "AVX512_E1"}
_MKL_CBWR_BRANCH, _MKL_CBWR_STRICT = 1, 0x10000
# The CPU features glibc's libm chooses its variants by, hidden from it (a GLIBC_TUNABLES entry).
GLIBC_MASK = "glibc.cpu.hwcaps=-AVX512F,-AVX2,-FMA,-FMA4,-AVX"
# Whether this process started with the mask (glibc reads it only then).
_STARTED_MASKED = GLIBC_MASK in os.environ.get("GLIBC_TUNABLES", "").split(":")
# The environments `bench latency --numerics-cost` times side by side: torch's own choice, each
# half of the pin alone, and the pin (what each choice costs).
COST_VARIANTS: dict[str, dict[str, str]] = {
    "native": {MODE_VARIABLE: "native"},
    "aten_default": {MODE_VARIABLE: "native", "ATEN_CPU_CAPABILITY": PINNED_ENV["ATEN_CPU_CAPABILITY"]},
    "mkl_compatible": {MODE_VARIABLE: "native", "MKL_CBWR": PINNED_ENV["MKL_CBWR"]},
    "glibc_baseline": {MODE_VARIABLE: "native", "GLIBC_TUNABLES": GLIBC_MASK},
    "pinned": {MODE_VARIABLE: "pinned"},
}
# torch threads a sweep samples with: some ATen reductions split their work by the thread count,
# so the count is part of what decides a job's bits, the same on every machine.
SAMPLING_THREADS = 1
# A job key's `numerics` under the pin: the same on every CPU (bump it when PINNED_ENV changes).
PINNED_KEY = "pinned-1"  # with SAMPLING_THREADS = 1


def numerics_mode(environ: MutableMapping[str, str] = os.environ) -> str:
    """`pinned` (the default) or `native`, from `GRASP_BENCH_NUMERICS`; anything else is refused."""
    mode = environ.get(MODE_VARIABLE, "pinned") or "pinned"
    if mode not in MODES:
        raise ValueError(f"{MODE_VARIABLE} must be one of {', '.join(MODES)}, got {mode!r}")
    return mode


def pin_cpu_numerics(environ: MutableMapping[str, str] | None = None) -> bool:
    """Set `PINNED_ENV` (overriding a user's own values) unless the mode is `native`.

    With no `environ`, this process's environment, left alone once torch is imported (torch has
    chosen its kernels by then; the run record and the job keys say which it chose). A given
    `environ` (a child process's) is always pinned. Returns whether the pin was set.
    """
    if numerics_mode(os.environ if environ is None else environ) == "native":
        return False
    if environ is None:
        if "torch" in sys.modules:
            return False
        environ = os.environ
    if platform.machine().lower() not in ("x86_64", "amd64"):
        return False
    if UNPINNED_VARIABLE not in environ:  # a restart under the pin keeps the first record
        environ[UNPINNED_VARIABLE] = json.dumps({k: environ.get(k) for k in [*PINNED_ENV, "GLIBC_TUNABLES"]})
    environ.update(PINNED_ENV)
    if sys.platform.startswith("linux"):
        tunables = [t for t in environ.get("GLIBC_TUNABLES", "").split(":") if t and t != GLIBC_MASK]
        tunables = [t for t in tunables if not t.startswith("glibc.cpu.hwcaps=")]  # ours decides
        environ["GLIBC_TUNABLES"] = ":".join([*tunables, GLIBC_MASK])
    return True


def unpinned_environment(environ: MutableMapping[str, str]) -> dict[str, str]:
    """A copy of `environ` as it was before `pin_cpu_numerics` changed it: the replaced values
    put back (the variables it had none of removed) and the record itself dropped. An
    environment with no record is copied as it is."""
    env = dict(environ)
    record = env.pop(UNPINNED_VARIABLE, None)
    for key, value in (json.loads(record) if record else {}).items():
        if value is None:
            env.pop(key, None)
        else:
            env[key] = value
    return env


def restart_pinned() -> None:
    """Start this command again (`os.execv`, same pid) under the pin, when the pin asks for the
    glibc mask and this process started without it; return when there is nothing to do.

    Called by the `grasp-bench` entry point alone, before anything else is imported, so the only
    cost is one interpreter start. A process that was started pinned never restarts (no loop).
    """
    if _STARTED_MASKED or not sys.platform.startswith("linux") or not pin_cpu_numerics():
        return
    os.execv(sys.executable, [sys.executable, *sys.orig_argv[1:]])  # the same interpreter options too


def pinned_in_effect(record: dict[str, Any] | None = None) -> bool:
    """Whether this process runs the pinned kernels: ATen `default`, MKL's `COMPATIBLE` branch
    in STRICT mode (or no MKL at all), on Linux glibc's baseline libm, and numpy's OpenBLAS
    kernel and ufunc loops as `PINNED_ENV` names them (read from the variables the process saw)."""
    record = numerics_record() if record is None else record
    env = record.get("env") or {}
    numpy_pinned = all(env.get(k) == PINNED_ENV[k] for k in ("OPENBLAS_CORETYPE", "NPY_DISABLE_CPU_FEATURES"))
    return record["cpu_capability"] == "DEFAULT" and record.get("glibc_masked") is not False and numpy_pinned and (
        record["mkl_branch"] is None or (record["mkl_branch"] == "COMPATIBLE" and record["mkl_strict"]))


def numerics_key(record: dict[str, Any] | None = None) -> str:
    """What a job key holds of the numerics: `PINNED_KEY` where the pin is in effect (the same
    trials on every CPU), else the kernels this CPU chose, so that such jobs never mix with
    pinned ones or with another CPU's."""
    record = numerics_record() if record is None else record
    if pinned_in_effect(record):
        return PINNED_KEY
    return f"native:{record['cpu']}:{record['cpu_capability']}:{record['blas']}:{record['mkl_branch']}"


def numerics_record() -> dict[str, Any]:
    """What decides this process's float results: the CPU, torch's build, the kernels in use.

    Keys: mode, machine, cpu, cpu_capability (ATen's), blas, mkl (version), mkl_branch (MKL's
    CNR branch in use, None without MKL), mkl_strict, glibc (version), glibc_masked (started
    under `GLIBC_MASK`; None off Linux), torch, torch_git, sampling_threads, env (the pin's
    variables as this process saw them).
    """
    import torch

    config = torch.__config__.show()
    blas = re.search(r"BLAS_INFO=(\w+)", config)
    mkl = re.search(r"Math Kernel Library Version ([\w.\-]+)", config)
    branch, strict = _mkl_branch()
    return {
        "mode": "pinned" if all(os.environ.get(k) == v for k, v in PINNED_ENV.items()) else "native",
        "machine": platform.machine(),
        "cpu": _cpu_model(),
        "cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "blas": blas.group(1) if blas else None,
        "mkl": mkl.group(1) if mkl else None,
        "mkl_branch": branch,
        "mkl_strict": strict,
        "torch": torch.__version__,
        "glibc": platform.libc_ver()[1] or None,
        "glibc_masked": _STARTED_MASKED if sys.platform.startswith("linux") else None,
        "torch_git": getattr(torch.version, "git_version", None),
        "sampling_threads": SAMPLING_THREADS,
        "env": {k: os.environ.get(k) for k in (*PINNED_ENV, "GLIBC_TUNABLES")},  # as this process saw them
    }


def _mkl_branch() -> tuple[str | None, bool | None]:
    """MKL's conditional-numerical-reproducibility branch in use, read from torch's own MKL
    (linked into libtorch_cpu); (None, None) where torch has no MKL."""
    lib = _torch_cpu_library()
    if lib is None or not hasattr(lib, "mkl_serv_cbwr_get"):
        return None, None
    code = lib.mkl_serv_cbwr_get(-1) & 0xFFFFFFFF  # MKL_CBWR_ALL: the branch and the STRICT bit
    return _MKL_BRANCHES.get(code & 0xFFFF, str(code & 0xFFFF)), bool(code & _MKL_CBWR_STRICT)


@cache
def _torch_cpu_library() -> ctypes.CDLL | None:
    import torch

    name = {"darwin": "libtorch_cpu.dylib", "win32": "torch_cpu.dll"}.get(sys.platform, "libtorch_cpu.so")
    path = os.path.join(os.path.dirname(torch.__file__), "lib", name)
    try:
        return ctypes.CDLL(path)
    except OSError:
        return None


def _cpu_model() -> str:
    """The processor's model name (Linux: /proc/cpuinfo), else what `platform` says."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()
