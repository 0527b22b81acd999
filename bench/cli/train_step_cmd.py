"""`grasp-bench bench train-step METHOD...`: milliseconds per training step per method, split
into data, encoder, head, loss, backward and optimiser (`methods.common.step_profile`)."""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.core.limits import positive_int

__all__ = ["configure", "run", "default_methods"]


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("methods", nargs="*", metavar="METHOD",
                        help="trainable methods (default: every main one, ablations left out)")
    parser.add_argument("--data", type=Path, default=None,
                        help="dataset whose train split feeds the steps (default: the embedded dataset; "
                             "the shipped recipe trains on the large set, whose meshes cost more per item)")
    parser.add_argument("--steps", type=positive_int, default=30, help="timed steps per method (default 30)")
    parser.add_argument("--warmup", type=int, default=5, help="untimed steps first (default 5)")
    parser.add_argument("--threads", type=positive_int, default=1, help="torch threads (default 1)")
    parser.add_argument("--data-workers", type=int, default=0,
                        help="loader processes making the items ahead of the step (default 0: in this one)")
    parser.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    parser.add_argument("--kernels", choices=("native", "pinned"), default="native",
                        help="CPU kernels to time the steps under, as `train --kernels` (default: native, "
                             "what `train` runs by default)")
    parser.add_argument("--arithmetic", action="store_true",
                        help="also count a step's multiply-adds (forward and backward) and time its matrix "
                             "products alone on random tensors of the same shapes: the step against its arithmetic")
    parser.add_argument("--out", type=Path, default=None, help="CSV: method, threads, steps/s and every phase")


def default_methods() -> list[str]:
    """Every trainable method that is no other method's variant (the ablations train alike)."""
    from grasp_bench.bench.core import registry

    names = []
    for name in registry.names():
        cls = registry.load_class(name)
        if cls.weights_of is None and cls.is_trainable() and cls.variant_of is None:
            names.append(name)
    return names


def run(args: argparse.Namespace) -> int:
    from grasp_bench.bench.core import registry
    from grasp_bench.bench.core.atomic import atomic_path, check_writable
    from grasp_bench.bench.runner.native_latency import run_under_kernels
    from grasp_bench.methods.common.step_profile import PHASES, phase_column, profile_training_steps

    if args.warmup < 0 or args.data_workers < 0:
        raise GraspBenchError("--warmup and --data-workers must be >= 0")
    methods = args.methods or default_methods()
    for name in methods:
        registry.load_class(name).check_trainable()  # every bad name refused before any timing
    if args.out is not None:
        check_writable(args.out)
    status = run_under_kernels(args.kernels, "times the steps")
    if status is not None:
        return status
    print(f"ms per training step (median of {args.steps} after {args.warmup} warm-up steps), "
          f"{args.threads} torch thread(s), {args.kernels} kernels, {args.data_workers} data worker(s), "
          f"data: {args.data or 'embedded'}")
    header = f"{'method':<14} {'steps/s':>7} {'step':>7}" + "".join(f" {p:>{max(7, len(p))}}" for p in PHASES)
    if args.arithmetic:
        header += f" {'GMAC':>6} {'bare mm':>7} {'step/mm':>7}"
    print(header)
    rows = []
    for name in methods:
        prof = profile_training_steps(name, args.data, steps=args.steps, warmup=args.warmup,
                                      threads=args.threads, seed=args.seed, data_workers=args.data_workers,
                                      arithmetic=args.arithmetic)  # fmt: skip
        rows.append(prof)
        line = f"{name:<14} {prof.steps_per_second:7.2f} {prof.step_ms:7.1f}"
        line += "".join(f" {prof.phase_ms[p]:>{max(7, len(p))}.1f}" for p in PHASES)
        if prof.macs is not None:
            line += f" {prof.macs / 1e9:6.2f} {prof.bare_matmul_ms:7.1f} {prof.step_ms / prof.bare_matmul_ms:7.2f}"
        print(line, flush=True)
    print("data includes its surface sample; head (no grad): network calls that make a loss's targets "
          "(GraspMF has no JVP: its semigroup target is two such calls); loss (rest): Lie maps, "
          "interpolants, draws and reductions; check: the finite-gradient test"
          + ("; GMAC: multiply-adds of a step (forward and backward), bare mm: its matrix products alone"
             if args.arithmetic else ""))
    if args.out is not None:
        with atomic_path(args.out) as tmp, open(tmp, "w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(["method", "threads", "data_workers", "steps_per_s", "step_ms",
                             *[phase_column(p) for p in PHASES],
                             "macs", "bare_matmul_ms"])  # fmt: skip
            for prof in rows:
                writer.writerow([prof.method, prof.threads, args.data_workers, round(prof.steps_per_second, 3),
                                 round(prof.step_ms, 3), *[round(prof.phase_ms[p], 3) for p in PHASES],
                                 prof.macs, None if prof.bare_matmul_ms is None else round(prof.bare_matmul_ms, 3)])
        print(f"wrote {args.out}")
    return 0
