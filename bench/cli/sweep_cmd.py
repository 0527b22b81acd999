"""`grasp-bench sweep`: methods x budgets x objects x seeds into a resumable results store."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from grasp_bench.bench.core.devices import add_device_argument
from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.core.limits import MAX_SWEEP_GRASPS, bounded_int
from grasp_bench.bench.core.observation import DEFAULT_VIEWS, OBSERVATIONS
from grasp_bench.bench.runner.orientation import ORIENTATIONS

if TYPE_CHECKING:
    from grasp_bench.bench.runner.plan import SweepConfig

# The main job (`grasp-bench sweep` with no options) on 2 cores: every object of `id` and `ood`,
# every method at T = 1, 2, 5, 10 and its native budget, 594 jobs in 7 min 20 s with its report
# (docs/experiments/run-times.md).
DEFAULT_GRASPS = 25


def comma_separated(cast: Callable[[str], Any], noun: str) -> Callable[[str], tuple]:
    """An argparse `type` for a comma-separated list of `cast` values (`noun`: what one is called,
    e.g. "integer"), refusing a bad or an empty list in one line."""
    def parse(text: str) -> tuple:
        try:
            values = tuple(cast(v) for v in text.split(",") if v.strip())
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected comma-separated {noun}s, got {text!r}") from None
        if not values:
            raise argparse.ArgumentTypeError(f"expected at least one {noun}")
        return values

    return parse


_ints = comma_separated(int, "integer")


def _names(text: str) -> tuple[str, ...]:
    return tuple(v.strip() for v in text.split(",") if v.strip())


def int_or_text(text: str) -> int | str:
    """An integer, or the text as given, for the command to refuse in one line by name."""
    try:
        return int(text)
    except ValueError:
        return text


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "sweep",
        help="run methods x budgets x objects x seeds (resumable)",
        description="Sample grasps with each method at each budget T on each object and seed, "
        "simulate every grasp, and store every trial in OUT/results.sqlite. Rerunning the same "
        "command skips finished jobs, so an interrupted sweep resumes where it stopped. Each "
        "method also runs once at its native budget. By default every object is presented in a "
        "seeded random orientation per seed (--orientation).",
    )
    parser.add_argument("--methods", type=_names, default=None,
                        help="comma-separated method names, or all (default: every method with a "
                             "checkpoint except variants such as GraspMF's ablations; all adds them)")
    parser.add_argument("--T", dest="budgets", type=_ints, default=(1, 2, 5, 10),
                        help="comma-separated step budgets (default: 1,2,5,10)")
    parser.add_argument("--split", dest="splits", type=_names, default=("id", "ood"),
                        help="comma-separated dataset splits (default: id,ood)")
    parser.add_argument("--objects", type=int, default=None, help="first K objects of each split (default: all)")
    parser.add_argument("--grasps", type=bounded_int(MAX_SWEEP_GRASPS, "the EMD of a job grows with its "
                                                     "square"), default=DEFAULT_GRASPS,
                        help=f"grasps sampled per job, at most {MAX_SWEEP_GRASPS} (default: {DEFAULT_GRASPS}, "
                             "sized so that the main job takes minutes; the published results use 100)")
    parser.add_argument("--seeds", type=_ints, default=(0,), help="comma-separated seeds (default: 0)")
    parser.add_argument("--workers", type=int, default=None,
                        help="simulation worker processes, >= 1 (default: CPU count)")
    parser.add_argument("--backend", choices=("local", "ray"), default="local",
                        help="where simulation runs (default: local processes)")
    parser.add_argument("--address", default=None, help="Ray cluster address (with --backend ray)")
    parser.add_argument("--data", type=Path, default=None, help="dataset folder (default: the embedded dataset)")
    parser.add_argument("--checkpoints", type=Path, default=None, help="checkpoint folder (default: shipped)")
    parser.add_argument("--series", type=Path, default=None, metavar="DIR",
                        help="a training run's folder (`train --keep-steps … --out DIR/NAME.pt`): every "
                             "checkpoint kept in DIR/steps/STEP/ becomes a row NAME@STEP, for success "
                             "rate against training compute (`report` draws it); instead of --checkpoints")
    parser.add_argument("--out", type=Path, default=Path("runs/default"), help="run folder (default: runs/default)")
    parser.add_argument("--latency-repeats", type=int, default=5,
                        help="timed sampler calls per (method, T) after 10 warm-up calls, >= 1 (default: 5)")
    parser.add_argument("--latency-threads", type=int, default=1,
                        help="torch threads while latency is timed, >= 1 (default: 1)")
    parser.add_argument("--orientation", choices=ORIENTATIONS, default="random",
                        help="random: each (object, seed) is shown to every method in one seeded "
                             "random rotation and the grasps are mapped back before simulation; "
                             "canonical: objects as stored (default: random)")
    parser.add_argument("--observation", choices=OBSERVATIONS, default="full",
                        help="full: every method sees the object's surface cloud; partial: it sees "
                             "each of the first --views stored single-view clouds, one job per view "
                             "(default: full)")
    parser.add_argument("--views", type=int, default=DEFAULT_VIEWS,
                        help=f"single views per object with --observation partial (default: {DEFAULT_VIEWS})")
    from grasp_bench.bench.cli.filter_options import add_filter_arguments

    add_filter_arguments(parser, many=True)
    add_device_argument(parser)
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(func=run)


def sweep_config(args: argparse.Namespace) -> SweepConfig:
    """The `SweepConfig` of parsed `grasp-bench sweep` arguments (bad values are one-line errors)."""
    from grasp_bench.bench.core.devices import resolve_device
    from grasp_bench.bench.runner.plan import SweepConfig

    if args.grasps < 1 or (args.objects is not None and args.objects < 1):
        raise GraspBenchError("--grasps and --objects must be positive")
    if min(args.budgets) < 1:
        raise GraspBenchError("--T budgets must be positive")
    return SweepConfig(
        out=args.out, methods=args.methods, budgets=args.budgets, splits=args.splits,
        objects=args.objects, grasps=args.grasps, seeds=args.seeds, workers=args.workers,
        backend=args.backend, address=args.address, data=args.data, checkpoints=args.checkpoints,
        series=args.series, latency_repeats=args.latency_repeats, latency_threads=args.latency_threads,
        orientation=args.orientation, observation=args.observation, views=args.views,
        device=resolve_device(args.device), filters=args.filters, oversample=args.oversample,
        filter_margin=args.filter_margin / 1e3, filter_min_points=args.filter_min_points,
    )  # fmt: skip


def run(args: argparse.Namespace) -> int:
    from grasp_bench.bench.runner.sweep import iter_failures, run_sweep
    from grasp_bench.reports.summary import summary_table

    config = sweep_config(args)
    try:
        result = run_sweep(config, progress=not args.no_progress)
    except KeyboardInterrupt:
        print(f"sweep stopped: finished jobs are kept in {args.out / 'results.sqlite'}; "
              "rerun the same command to resume", file=sys.stderr)
        raise
    if result.skipped_methods:
        print(f"not run (no checkpoint): {', '.join(result.skipped_methods)} ({_why_skipped(config)})")
    print(f"jobs: {result.planned} planned, {result.skipped} already done, "
          f"{result.done} run now, {len(result.failed)} failed  ->  {result.store} "
          f"(orientation {config.orientation}, observation {config.observation})")
    print(summary_table(result.store))
    if (warning := result.busy_warning()) is not None:
        print(warning, file=sys.stderr)
    for (method, T), message in result.untimed.items():
        print(f"latency of {method} T={T} not measured ({message}); the next run times it again")
    if result.failed:
        print(f"\n{len(result.failed)} job(s) failed:")
        for line in iter_failures(result):
            print(f"  {line}")
    return 1 if result.failed or result.untimed else 0


def _why_skipped(config: SweepConfig) -> str:
    """Why the learned methods of a default sweep found no checkpoint (a mistyped folder above all)."""
    from grasp_bench.bench.core.paths import checkpoint_dir

    if config.series is not None:
        return f"not kept at those steps of {config.series} (yet)"
    where = config.checkpoints if config.checkpoints is not None else checkpoint_dir()
    if not where.is_dir():
        return f"the checkpoint folder {where} does not exist; check --checkpoints"
    return (f"their files are not in {where}; train them with `grasp-bench train NAME` and sweep "
            "with --checkpoints runs/train")
