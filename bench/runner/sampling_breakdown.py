"""Where one sampling call's time goes, per (method, T): `grasp-bench bench latency --breakdown`.

The call is the one `bench latency` times: encode the object once, then T steps for n grasps.
Its time is split by wrapping entry points for the duration of the measurement (the samplers'
code is untouched), exclusively (`phase_clock.PhaseClock`: a wrapped call inside another pauses
the outer one's clock):

* `encoder`: the sampler's `encode`, everything inside it;
* `network`: every forward of the sampler's network (`sampler.net`, the module the NFE counter
  is attached to, and its sub-modules, e.g. BRIDGER-CVAE's source decoder, called once per
  call) and `torch.autograd.grad`, the backward through it of the samplers that follow an
  energy's gradient (SE3Dif, VSIGD);
* `lie`: the Lie-group maps and projections of `LIE_FUNCTIONS` (exp/log on SO(3) and SE(3),
  the SVD projection, Gram-Schmidt, the flow map, the Munthe-Kaas steps), wherever they are
  called, inside the network's forward too (GraspMF's SVD head counts here, not as network);
* `other`: the rest of the call (prior draws, Python loops, integrator arithmetic, conversions).

Beside it, each sampler's step against its own arithmetic: one network evaluation at the call's
shapes (the first one of a call, replayed; forward and, for a gradient sampler, the backward to
the pose) is counted with `torch.utils.flop_counter.FlopCounterMode` (multiply-adds = FLOPs / 2),
its mm / addmm / bmm calls are recorded, and a bare chain of matmuls of those shapes on random
tensors is timed on the same threads. `x_bare = step_ms / bare_matmul_ms` per step, with
`step_ms = (call - encoder) / T` and `bare_matmul_ms` the chain times the evaluations per step
(NFE / T): about 1 for a sampler whose step is its network's arithmetic.
"""

from __future__ import annotations

import contextlib
import math
import statistics
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd
import torch
from torch import nn
from torch.utils._python_dispatch import TorchDispatchMode
from torch.utils.flop_counter import FlopCounterMode

from grasp_bench.bench.core import registry
from grasp_bench.bench.core.devices import synchronize
from grasp_bench.bench.core.interface import GraspSampler, ObjectObservation
from grasp_bench.bench.core.threads import pinned_threads
from grasp_bench.bench.runner import metrics
from grasp_bench.bench.runner.phase_clock import PhaseClock

__all__ = ["PHASES", "LIE_FUNCTIONS", "BREAKDOWN_COLUMNS", "Matmul", "Arithmetic", "BreakdownRow",
           "count_arithmetic", "network_arithmetic", "matmul_chain", "bare_matmul_ms", "instrumented", "time_phases",
           "breakdown_methods", "breakdown_frame", "format_breakdown", "breakdown_path"]  # fmt: skip

PHASES = ("encoder", "network", "lie", "other")
# Lie-group maps and projections, as "module.function"; a module not imported is skipped (its
# functions cannot run). Every module of the sampler's package holding one of them by that name
# is patched, the defining one included (GraspMF's loop calls `flow_map` from its own module).
LIE_FUNCTIONS: tuple[str, ...] = (
    *(f"grasp_bench.bench.core.lie.{f}" for f in ("hat", "vee", "so3_exp", "so3_log", "so3_angle", "so3_geodesic",
                                                  "matrix_to_quaternion", "quaternion_to_matrix",
                                                  "project_to_so3", "gram_schmidt_6d")),
    *(f"grasp_bench.methods.common.se3.{f}" for f in ("relative_log", "lie_euler_step", "interpolate")),
    "grasp_bench.methods.graspmf.flow.average_velocity",
    "grasp_bench.methods.graspmf.flow.flow_map",
    "grasp_bench.methods.egf.rkmk.dexp_inv",
    "grasp_bench.methods.egf.rkmk.rkmk4_step",  # the RKMK4 update; its field calls count as network
)  # fmt: skip
_MATMULS = ("mm", "addmm", "bmm", "baddbmm")


@dataclass(frozen=True)
class Matmul:
    """One matrix-multiply call as dispatched: `op` (mm, addmm, bmm or baddbmm), its tensor
    operands' shapes in argument order (addmm: bias (N,) or (M, N), A (M, K), B (K, N)), whether
    each was a transposed view (stride 1 along its rows), and the dtype."""

    op: str
    shapes: tuple[tuple[int, ...], ...]
    transposed: tuple[bool, ...]
    dtype: torch.dtype

    @property
    def macs(self) -> int:
        """Multiply-adds: M K N for (M, K) @ (K, N), times the batch for bmm."""
        a, b = self.shapes[-2:]
        return math.prod(a) * b[-1]


@dataclass(frozen=True)
class Arithmetic:
    """What one network evaluation computes.

    Attributes:
        macs: multiply-adds of every op FlopCounterMode counts (FLOPs / 2).
        matmuls: the mm / addmm / bmm / baddbmm calls, in order.
        backward: the evaluation includes the backward to the pose (gradient samplers).
    """

    macs: int
    matmuls: tuple[Matmul, ...]
    backward: bool


class _MatmulRecorder(TorchDispatchMode):
    """Records every matrix-multiply call (`Matmul`) dispatched while it is active."""

    def __init__(self) -> None:
        super().__init__()
        self.calls: list[Matmul] = []

    def __torch_dispatch__(self, func: Any, types: Any, args: tuple = (), kwargs: dict | None = None) -> Any:
        kwargs = kwargs or {}
        name = getattr(getattr(func, "overloadpacket", None), "__name__", "")
        if name in _MATMULS:
            tensors = [a for a in args if isinstance(a, torch.Tensor)]
            self.calls.append(Matmul(name, tuple(tuple(t.shape) for t in tensors),
                                     tuple(t.dim() >= 2 and t.stride(-2) == 1 and t.shape[-1] > 1 for t in tensors),
                                     tensors[-1].dtype))  # fmt: skip
        elif isinstance(func, torch._ops.OpOverload):
            # A composite op (`aten.linear` under inference mode reaches a mode whole): its parts,
            # as FlopCounterMode sees them.
            with self:
                out = func.decompose(*args, **kwargs)
            if out is not NotImplemented:
                return out
        return func(*args, **kwargs)


def count_arithmetic(fn: Callable[[], Any]) -> tuple[int, tuple[Matmul, ...]]:
    """Multiply-adds (FlopCounterMode FLOPs / 2) and matmul calls of running `fn()` once."""
    recorder = _MatmulRecorder()
    with FlopCounterMode(display=False) as flops, recorder:
        fn()
    return flops.get_total_flops() // 2, tuple(recorder.calls)


def _tensors(out: Any) -> list[torch.Tensor]:
    """The tensors of a network's output (a tensor or a tuple of them)."""
    items = out if isinstance(out, (tuple, list)) else (out,)
    return [t for t in items if isinstance(t, torch.Tensor) and t.is_floating_point()]


@contextlib.contextmanager
def _patched(obj: Any, name: str, value: Any) -> Iterator[None]:
    """`obj.name = value` for the block, the instance's own attribute (if any) restored after."""
    had, old = name in vars(obj), vars(obj).get(name)
    setattr(obj, name, value)
    try:
        yield
    finally:
        if had:
            setattr(obj, name, old)
        else:
            delattr(obj, name)


class _Captured(Exception):
    """Raised by the recording forward once it holds the first call's arguments."""


def _first_network_call(sampler: GraspSampler, encoding: Any, n: int, T: int) -> tuple[tuple, dict, list[bool]]:
    """The positional and keyword arguments of the first `sampler.net` call of a sampling call,
    and which positional ones required grad (the pose a gradient sampler differentiates by)."""
    seen = []

    def record(*args: Any, **kwargs: Any) -> Any:
        seen.append((args, kwargs, [isinstance(a, torch.Tensor) and a.requires_grad for a in args]))
        raise _Captured  # the rest of the call is not needed

    with _patched(sampler.net, "forward", record), contextlib.suppress(_Captured):
        sampler.sample(encoding, n=n, T=T, seed=0)
    if not seen:
        raise ValueError(f"{type(sampler).__name__} made no network call in a sampling call")
    return seen[0]


def network_arithmetic(sampler: GraspSampler, encoding: Any, n: int) -> Arithmetic | None:
    """One evaluation of `sampler.net` at n grasps, replayed from the first call of a T = 1
    sampling call under the sampler's `grad_mode()`: forward, plus the backward to the arguments
    that required grad (the pose a Langevin sampler differentiates by), as the sampler runs it.
    None for a sampler without a torch network (`sampler.net`)."""
    if not isinstance(getattr(sampler, "net", None), nn.Module):
        return None
    with sampler.grad_mode():
        args, kwargs, needs_grad = _first_network_call(sampler, encoding, n, 1)
        backward = any(needs_grad)

        def evaluation() -> None:
            # A non-leaf view to differentiate by: FlopCounterMode's module tracker rejects leaves.
            inputs = [a.detach().requires_grad_(True).view_as(a) if g else a for a, g in zip(args, needs_grad)]
            with contextlib.nullcontext() if backward else torch.no_grad():
                out = sampler.net(*inputs, **kwargs)
                if backward:
                    total = sum(t.sum() for t in _tensors(out))
                    torch.autograd.grad(total, [a for a, g in zip(inputs, needs_grad) if g], allow_unused=True)

        macs, matmuls = count_arithmetic(evaluation)
    return Arithmetic(macs, matmuls, backward)


def _operand(shape: tuple[int, ...], transposed: bool, dtype: torch.dtype, device: torch.device) -> torch.Tensor:
    """A random tensor of `shape`, laid out as a transposed view when the original was one."""
    if not transposed:
        return torch.randn(shape, dtype=dtype, device=device)
    return torch.randn((*shape[:-2], shape[-1], shape[-2]), dtype=dtype, device=device).transpose(-1, -2)


def matmul_chain(matmuls: Sequence[Matmul], device: str | torch.device = "cpu") -> Callable[[], None]:
    """A call that runs `matmuls` back to back on random tensors of their shapes, layouts and
    dtypes (made once, here): the network's matrix products and nothing else."""
    ops = {"mm": torch.mm, "addmm": torch.addmm, "bmm": torch.bmm, "baddbmm": torch.baddbmm}
    chain = [(ops[m.op], [_operand(s, t, m.dtype, torch.device(device)) for s, t in zip(m.shapes, m.transposed)])
             for m in matmuls]  # fmt: skip

    def run() -> None:
        for op, operands in chain:
            op(*operands)

    return run


def bare_matmul_ms(matmuls: Sequence[Matmul], threads: int = 1, device: str | torch.device = "cpu",
                   warmup: int = 5, repeats: int = 20) -> float:  # fmt: skip
    """Median ms of `matmul_chain(matmuls)`, torch pinned to `threads`."""
    run = matmul_chain(matmuls, device)
    return metrics.measure_latency(run, warmup=warmup, repeats=repeats, threads=threads).median_ms


def _lie_targets(package: str) -> list[tuple[dict[str, Any], str, Callable[..., Any]]]:
    """(module namespace, name, function) for every loaded module of `grasp_bench` or `package`
    that holds one of `LIE_FUNCTIONS` under its name (its own definition or an import of it)."""
    originals = []
    for dotted in LIE_FUNCTIONS:
        home, name = dotted.rsplit(".", 1)
        fn = vars(sys.modules[home]).get(name) if home in sys.modules else None
        if callable(fn):
            originals.append((name, fn))
    roots = {"grasp_bench", package}
    targets = []
    for module_name, module in list(sys.modules.items()):
        if module is None or module_name.split(".")[0] not in roots:
            continue
        namespace = vars(module)
        targets += [(namespace, name, fn) for name, fn in originals if namespace.get(name) is fn]
    return targets


@contextlib.contextmanager
def instrumented(sampler: GraspSampler, clock: PhaseClock) -> Iterator[None]:
    """Count `sampler`'s calls into `clock`'s phases (`PHASES` but `other`) while the block runs.

    `encoder` is inclusive (nothing inside `encode` is split off); `network` pauses for the Lie
    maps it calls, and a Lie map pauses for the network calls it makes (an RKMK4 step's field).
    On a GPU every phase boundary waits for the queued work, so each phase holds its kernels.
    """
    stack: list[str] = []  # the phases open now, innermost last
    sync = str(getattr(sampler, "device", "cpu")) != "cpu"

    def timed(fn: Callable[..., Any], phase: str, within: frozenset[str]) -> Callable[..., Any]:
        def call(*args: Any, **kwargs: Any) -> Any:
            if stack and stack[-1] in within:  # already counted by the phase that is open
                return fn(*args, **kwargs)
            if sync:
                synchronize()
            stack.append(phase)
            try:
                with clock.phase(phase):
                    out = fn(*args, **kwargs)
                    if sync:
                        synchronize()
                    return out
            finally:
                stack.pop()

        return call

    in_network, in_lie = frozenset({"encoder", "network"}), frozenset({"encoder", "lie"})
    with contextlib.ExitStack() as patches:
        patches.enter_context(_patched(sampler, "encode", timed(sampler.encode, "encoder", frozenset({"encoder"}))))
        net = getattr(sampler, "net", None)
        if isinstance(net, nn.Module):
            for module in net.modules():
                patches.enter_context(_patched(module, "forward", timed(module.forward, "network", in_network)))
            patches.enter_context(_patched(torch.autograd, "grad", timed(torch.autograd.grad, "network", in_network)))
        for namespace, name, fn in _lie_targets(type(sampler).__module__.split(".")[0]):
            namespace[name] = timed(fn, "lie", in_lie)
            patches.callback(namespace.__setitem__, name, fn)
        yield


@dataclass(frozen=True)
class PhaseTimes:
    """A call's times in ms, each the mean over the timed calls whose wall time lies between its
    quartiles (robust to a busy machine's outliers, and additive: the phases sum to the call):
    the whole call, each of `PHASES`, the sampling part per step ((call - encoder) / T) and the
    reference timed beside each call (NaN without one)."""

    call_ms: float
    phase_ms: dict[str, float]
    step_ms: float
    reference_ms: float = float("nan")


def _timed_ms(fn: Callable[[], Any]) -> float:
    start = time.perf_counter()
    fn()
    synchronize()
    return (time.perf_counter() - start) * 1e3


def _inner_half(walls: Sequence[float]) -> list[int]:
    """Indices of the calls whose wall time lies between the quartiles (at least one)."""
    order = sorted(range(len(walls)), key=walls.__getitem__)
    drop = len(walls) // 4
    return order[drop:max(len(walls) - drop, drop + 1)]


def time_phases(sampler: GraspSampler, observation: ObjectObservation, n: int, T: int, warmup: int = 10,
                repeats: int = 20, threads: int = 1, reference: Callable[[], Any] | None = None) -> PhaseTimes:  # fmt: skip
    """Time `repeats` instrumented calls `sample(encode(observation), n, T, seed=0)` after the
    warm-up `metrics.measure_latency` makes (`warmup` calls, fewer after 2 s), under the
    sampler's `grad_mode()` with torch pinned to `threads`; `other` = call - the other phases.

    `reference` (e.g. a `matmul_chain` per step) is timed right after each call, and kept or
    dropped with it, so that a step and its reference are neighbours: a machine whose speed
    drifts over minutes moves both alike.
    """
    clock = PhaseClock()
    rows: list[dict[str, float]] = []  # per timed call: wall, PHASES, reference
    with pinned_threads(threads), sampler.grad_mode(), instrumented(sampler, clock):
        warm_since = time.perf_counter()
        for done in range(warmup):
            if done >= metrics.MIN_WARMUP and time.perf_counter() - warm_since >= metrics.WARMUP_SECONDS:
                break
            sampler.sample(sampler.encode(observation), n=n, T=T, seed=0)
        if reference is not None:
            reference()  # its tensors touched once before it is timed
        synchronize()
        for _ in range(repeats):
            clock.reset()
            wall = _timed_ms(lambda: sampler.sample(sampler.encode(observation), n=n, T=T, seed=0))
            seconds = clock.reset()
            row = {p: seconds.get(p, 0.0) * 1e3 for p in PHASES[:-1]}
            row["other"] = max(wall - sum(row.values()), 0.0)
            row["wall"] = wall
            row["reference"] = _timed_ms(reference) if reference is not None else float("nan")
            rows.append(row)
    kept = [rows[i] for i in _inner_half([r["wall"] for r in rows])]
    mean = {key: statistics.fmean(r[key] for r in kept) for key in ("wall", "reference", *PHASES)}
    return PhaseTimes(mean["wall"], {p: mean[p] for p in PHASES}, (mean["wall"] - mean["encoder"]) / T,
                      mean["reference"])  # fmt: skip


@dataclass(frozen=True)
class BreakdownRow:
    """One (method, T) of `bench latency --breakdown`; times in ms (`PhaseTimes`: means over the
    timed calls between the call's quartiles).

    Attributes:
        call_ms: the instrumented call (encode once, then T steps); encoder_ms, network_ms,
            lie_ms, other_ms: its phases (`PHASES`), summing to at most call_ms.
        step_ms: (call - encoder) / T, the sampling part per step.
        mmacs_per_step: the network's multiply-adds per step, in millions (one evaluation times
            NFE / T); NaN without a torch network.
        backward: the count includes the backward to the pose (gradient samplers).
        bare_matmul_ms: a bare chain of the network's matmul shapes, per step.
        x_bare: step_ms / bare_matmul_ms.
    """

    method: str
    T: int
    nfe: int
    call_ms: float
    encoder_ms: float
    network_ms: float
    lie_ms: float
    other_ms: float
    step_ms: float
    mmacs_per_step: float
    backward: bool
    bare_matmul_ms: float
    x_bare: float
    torch_threads: int


BREAKDOWN_COLUMNS = list(BreakdownRow.__dataclass_fields__)


def _method_rows(name: str, sampler: GraspSampler, budgets: Sequence[int], observation: ObjectObservation,
                 grasps: int, warmup: int, repeats: int, threads: int) -> list[BreakdownRow]:  # fmt: skip
    """`BreakdownRow`s of one loaded sampler at each budget (the arithmetic counted once)."""
    with pinned_threads(threads), sampler.grad_mode():
        encoding = sampler.encode(observation)
        arithmetic = network_arithmetic(sampler, encoding, grasps)
        nfes = {T: sampler.sample(encoding, n=grasps, T=T, seed=0).nfe for T in budgets}
    chain = (matmul_chain(arithmetic.matmuls, getattr(sampler, "device", "cpu"))
             if arithmetic is not None and arithmetic.matmuls else None)  # fmt: skip
    rows = []
    for T in budgets:
        per_step = nfes[T] / T  # network evaluations per step
        evaluations = max(round(per_step), 1)
        reference = None if chain is None or not nfes[T] else (lambda k=evaluations: [chain() for _ in range(k)])
        times = time_phases(sampler, observation, grasps, T, warmup, repeats, threads, reference)
        # The chain ran whole evaluations per step; scale to the exact NFE / T (se3dif-fit at T = 1: 52).
        bare = times.reference_ms * per_step / evaluations
        rows.append(BreakdownRow(
            name, T, nfes[T], times.call_ms, *(times.phase_ms[p] for p in PHASES), times.step_ms,
            arithmetic.macs * per_step / 1e6 if arithmetic is not None else float("nan"),
            arithmetic is not None and arithmetic.backward, bare, times.step_ms / bare if bare > 0 else float("nan"),
            threads,
        ))  # fmt: skip
    return rows


def breakdown_methods(methods: list[str] | None, budgets: tuple[int, ...], observation: ObjectObservation,
                      checkpoints: Path | None = None, grasps: int = 100, warmup: int = 10, repeats: int = 20,
                      threads: int = 1, device: str = "cpu") -> list[BreakdownRow]:  # fmt: skip
    """The breakdown of every method (None: every one with a checkpoint, as `bench latency`
    picks them) at each budget and its native one, torch pinned to `threads`, on `device`."""
    rows = []
    for entry, cls, checkpoint in registry.runnable(methods, checkpoints)[0]:
        sampler = cls.load(checkpoint, device=device)
        budgets_here = sorted(set(budgets) | {sampler.native_T})
        rows += _method_rows(entry.name, sampler, budgets_here, observation, grasps, warmup, repeats, threads)
    return rows


def breakdown_frame(rows: list[BreakdownRow]) -> pd.DataFrame:
    """One row per (method, T), the columns of `BreakdownRow` (= `BREAKDOWN_COLUMNS`)."""
    return pd.DataFrame([r.__dict__ for r in rows], columns=BREAKDOWN_COLUMNS)


def format_breakdown(frame: pd.DataFrame, limit: float = 2.0) -> list[str]:
    """Per (method, T) with a network: its step split per step against its network's arithmetic;
    then which methods' steps, at their largest T timed (the per-call costs, such as the prior
    draw and the last projection, spread over the steps), are within `limit` times their bare
    matmuls and which are not."""
    lines = []
    for r in frame.itertuples():
        if not r.nfe or not r.bare_matmul_ms > 0:
            continue
        per = {p: getattr(r, f"{p}_ms") / r.T for p in ("network", "lie", "other")}
        kind = "forward+backward" if r.backward else "forward"
        lines.append(f"{r.method} T={r.T}: step {r.step_ms:.2f} ms = network {per['network']:.2f} + lie "
                     f"{per['lie']:.2f} + other {per['other']:.2f}; its network ({kind}) {r.mmacs_per_step:.1f} "
                     f"MMAC, a bare matmul chain {r.bare_matmul_ms:.2f} ms: x_bare {r.x_bare:.2f}")  # fmt: skip
    timed = frame[frame.x_bare.notna()]
    if len(timed):
        last = timed.loc[timed.groupby("method", sort=False)["T"].idxmax()]
        within = [f"{r.method} T={r.T} ({r.x_bare:.2f})" for r in last.itertuples() if r.x_bare <= limit]
        above = [f"{r.method} T={r.T} ({r.x_bare:.2f})" for r in last.itertuples() if r.x_bare > limit]
        lines.append(f"x_bare at each method's largest T: within {limit:g}x of its network's bare matmuls: "
                     f"{', '.join(within) or 'none'}; above: {', '.join(above) or 'none'}")  # fmt: skip
    return lines


def breakdown_path(out: Path) -> Path:
    """Where `--breakdown` writes beside `--out FILE.csv`: FILE.breakdown.csv."""
    return out.with_name(f"{out.stem}.breakdown{out.suffix or '.csv'}")
