"""`grasp-bench bench latency`: the median latency of one call per (method, T) with its ratios,
and, on request, the call split into its phases (`--breakdown`), timed through a cloud filter
(`--filter`) or under each half of the numerics pin (`--numerics-cost`)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from grasp_bench.bench.core.atomic import atomic_path, check_writable
from grasp_bench.bench.core.devices import add_device_argument
from grasp_bench.bench.core.errors import GraspBenchError

if TYPE_CHECKING:
    import pandas as pd

    from grasp_bench.bench.core.interface import ObjectObservation
    from grasp_bench.sim.cloud_filter import CloudFilter

__all__ = ["configure", "run", "filter_path"]


def _run_numerics_cost(args: argparse.Namespace) -> int:
    """`bench latency --numerics-cost`: the same timings in one child process per variant of
    `bench.core.numerics.COST_VARIANTS` (torch picks its kernels when it starts, so a variant needs a
    process of its own), then each latency over the native one."""
    import subprocess
    import sys
    import tempfile

    import pandas as pd

    from grasp_bench.bench.core.numerics import COST_VARIANTS, MODE_VARIABLE
    from grasp_bench.bench.runner.native_latency import native_environment

    if args.out:
        check_writable(args.out)
    argv = ["bench", "latency", "--T", args.budgets, "--grasps", str(args.grasps), "--repeats", str(args.repeats),
            "--latency-threads", str(args.threads), "--device", args.device]
    for flag, value in (("--methods", args.methods), ("--data", args.data), ("--checkpoints", args.checkpoints)):
        if value is not None:
            argv += [flag, str(value)]
    frames = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, env in COST_VARIANTS.items():
            print(f"timing under {name} numerics ...", flush=True)
            csv = Path(tmp) / f"{name}.csv"
            kernels = "pinned" if env.get(MODE_VARIABLE) == "pinned" else "native"
            done = subprocess.run([sys.executable, "-m", "grasp_bench.bench", *argv, "--kernels", kernels,
                                   "--out", str(csv)],
                                  env={**native_environment(), **env}, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.PIPE, text=True)
            if done.returncode != 0:
                last = (done.stderr.strip().splitlines() or ["no message"])[-1]
                raise GraspBenchError(f"timing under {name} numerics failed: {last}")
            frames.append(pd.read_csv(csv)[["method", "T", "latency_ms_median"]].rename(
                columns={"latency_ms_median": name}))
    table = frames[0]
    for frame in frames[1:]:
        table = table.merge(frame, on=["method", "T"])
    for name in list(COST_VARIANTS)[1:]:
        table[f"x_{name}"] = (table[name] / table["native"]).round(3)
    print(table.to_string(index=False))
    ratios = table[[f"x_{n}" for n in list(COST_VARIANTS)[1:]]]
    print("median ratio to native: " + ", ".join(f"{c[2:]} {ratios[c].median():.2f}x" for c in ratios))
    if args.out:
        with atomic_path(args.out) as tmp_csv:
            table.to_csv(tmp_csv, index=False)
    return 0


def configure(parser: argparse.ArgumentParser) -> None:
    """The options of `bench latency`."""
    parser.add_argument("--methods", default=None,
                        help="comma-separated methods, or all (default: every method with a checkpoint "
                             "except variants such as GraspMF's ablations)")
    parser.add_argument("--T", dest="budgets", default="1,5", help="comma-separated budgets (default 1,5)")
    parser.add_argument("--grasps", type=int, default=100, help="grasps sampled per call (default 100)")
    parser.add_argument("--repeats", type=int, default=20, help="timed calls after 10 warm-ups (default 20)")
    parser.add_argument("--data", type=Path, default=None, help="dataset (default: embedded); its first id object")
    parser.add_argument("--checkpoints", type=Path, default=None, help="checkpoint folder (default: shipped)")
    parser.add_argument("--latency-threads", dest="threads", type=int, default=1,
                        help="torch threads for every timing, restored after (default 1)")
    add_device_argument(parser)
    parser.add_argument("--against", default="graspmf:5", metavar="METHOD:T",
                        help="the call every latency is compared with, in the column x_against (default "
                             "graspmf:5; left out when the run does not time it)")
    parser.add_argument("--out", type=Path, default=None,
                        help="CSV: method,T,nfe,latency_ms_median,latency_ms_iqr,torch_threads,"
                             "encoder_ms,sample_ms,encoder_share,other_load,busy[,x_against]; with --breakdown "
                             "also OUT.breakdown.csv, with --filter OUT.filter.csv")
    parser.add_argument("--kernels", choices=("native", "pinned"), default="native",
                        help="CPU kernels to time under: native, the ones torch picks on this CPU (what a "
                             "deployment waits for; the default), or pinned, the numerics pin's (what a sweep "
                             "samples with; docs/determinism.md)")
    parser.add_argument("--numerics-cost", action="store_true",
                        help="time every call under torch's own CPU kernels, under each half of the numerics "
                             "pin alone and under the pin (one process each, in one run) and print the "
                             "latencies and their ratios to the native ones (docs/determinism.md)")
    parser.add_argument("--breakdown", action="store_true",
                        help="also split one call per (method, T) into encoder, network, Lie maps and the rest, "
                             "beside the network's multiply-adds per step and a bare chain of its matmul shapes "
                             "(x_bare = step / bare matmuls); with --out, into OUT.breakdown.csv too")
    from grasp_bench.bench.cli.filter_options import add_filter_arguments

    add_filter_arguments(parser, many=False, purpose="also time each call through this filter, drawing K x "
                                                     "--grasps grasps (with --out, into OUT.filter.csv)")


def run(args: argparse.Namespace) -> int:
    """Median latency of one batch per (method, T), native T included, with the encoder's share
    and ratios from this run, and a warning when the machine was busy while timing. Timed under
    the kernels torch picks on this CPU: a pinned process runs the command again without the pin.
    With `--filter`, each call is also timed through the cloud filter (`_print_filtered`)."""
    import sys

    import pandas as pd

    from grasp_bench.bench.cli.filter_options import cloud_filter_from_args
    from grasp_bench.bench.core.limits import MAX_PREDICT_GRASPS

    check = cloud_filter_from_args(args, MAX_PREDICT_GRASPS, f"one call may draw ({MAX_PREDICT_GRASPS})")  # before any timing
    if args.numerics_cost:
        if args.breakdown or check is not None:
            raise GraspBenchError("--numerics-cost is a run of its own: leave out --breakdown and --filter")
        return _run_numerics_cost(args)
    from grasp_bench.bench.core.numerics import pinned_in_effect

    if args.kernels == "pinned" and not pinned_in_effect():
        raise GraspBenchError("--kernels pinned times under the numerics pin, which this process runs without "
                              "(unset GRASP_BENCH_NUMERICS=native and run grasp-bench as a command)")
    if args.kernels == "native" and pinned_in_effect() and args.device == "cpu":  # what a deployment waits for
        from grasp_bench.bench.runner.native_latency import rerun_natively

        return rerun_natively()

    from grasp_bench.bench.data import load_manifest, read_grasp_file
    from grasp_bench.bench.core.devices import resolve_device
    from grasp_bench.bench.runner.latency import (
        against_column,
        cpu_description,
        format_ratios,
        format_shares,
        latency_frame,
        measure_methods,
        parse_against,
    )
    from grasp_bench.bench.runner.machine_load import LoadReading, busy_warning, machine_cores
    from grasp_bench.bench.runner.objects import load_bench_object
    from grasp_bench.bench.runner.sampling_breakdown import breakdown_path

    try:
        budgets = tuple(int(t) for t in args.budgets.split(","))
    except ValueError:
        raise GraspBenchError(f"--T must be comma-separated integers, got {args.budgets!r}") from None
    if args.grasps < 1 or args.repeats < 1 or min(budgets) < 1 or args.threads < 1:
        raise GraspBenchError("--grasps, --repeats, --T and --latency-threads must be positive")
    try:
        against = parse_against(args.against)
    except ValueError as exc:
        raise GraspBenchError(f"--against: {exc}") from None
    device = resolve_device(args.device)
    if args.out:
        check_writable(args.out)  # before timing, not after
        if args.breakdown:
            check_writable(breakdown_path(args.out))
        if check is not None:
            check_writable(filter_path(args.out))
    manifest = load_manifest(args.data)
    split = "id" if manifest.files("id") else manifest.split_names()[0]
    obj = load_bench_object(read_grasp_file(manifest.files(split)[0], manifest.mesh_root), split)
    methods = [m.strip() for m in args.methods.split(",") if m.strip()] if args.methods else None
    rows = measure_methods(methods, budgets, obj.observation, args.checkpoints, args.grasps,
                           warmup=10, repeats=args.repeats, threads=args.threads, device=device)  # fmt: skip
    frame = latency_frame(rows)
    ratio = against_column(frame, *against)
    if ratio is not None:
        frame["x_against"] = ratio.round(3)
    print(f"object {obj.object_id}, {args.grasps} grasps per call, on {device} (host: {cpu_description()}), "
          f"torch pinned to {args.threads} thread(s) while timing")
    print(frame.to_string(index=False))
    if ratio is not None:
        print(f"x_against: latency / latency({against[0]} T={against[1]}) in this run")
    else:
        print(f"x_against left out: {against[0]} T={against[1]} was not timed in this run")
    for line in [*format_shares(frame), *format_ratios(frame)]:
        print(line)
    parts = _print_breakdown(args, methods, budgets, obj.observation, device) if args.breakdown else None
    filtered = (_print_filtered(args, methods, budgets, obj.observation, device, check, frame, against)
                if check is not None else None)
    busy = pd.concat([frame, filtered])[lambda f: f.busy.astype(bool)] if filtered is not None else frame[frame.busy]
    if len(busy):
        worst = LoadReading(float(busy.other_load.max()), machine_cores(), "")
        timed = ", ".join(f"{r.method} T={r.T}" for r in busy.itertuples())
        print(busy_warning(worst, args.threads, timed), file=sys.stderr)
    if args.out:
        with atomic_path(args.out) as tmp:
            frame.to_csv(tmp, index=False)
        if parts is not None:
            with atomic_path(breakdown_path(args.out)) as tmp:
                parts.to_csv(tmp, index=False)
        if filtered is not None:
            with atomic_path(filter_path(args.out)) as tmp:
                filtered.to_csv(tmp, index=False)
    return 0


def filter_path(out: Path) -> Path:
    """Where `bench latency --filter --out FILE.csv` writes its filtered rows: FILE.filter.csv."""
    return out.with_name(f"{out.stem}.filter{out.suffix or '.csv'}")


def _print_filtered(args: argparse.Namespace, methods: list[str] | None, budgets: tuple[int, ...],
                    observation: ObjectObservation, device: str, check: CloudFilter, raw: pd.DataFrame,
                    against: tuple[str, int]) -> pd.DataFrame:
    """`--filter NAME`: time each call through the filter, print the rows and what the filter
    costs beside its draw; `x_against` divides by the raw `against` call of this run (`raw`)."""
    from grasp_bench.bench.runner.filter_latency import filter_latency_frame, format_filter_costs, measure_filtered
    from grasp_bench.bench.runner.latency import against_column

    rows = measure_filtered(methods, budgets, observation, check, args.filters, args.oversample, args.checkpoints,
                            args.grasps, warmup=10, repeats=args.repeats, threads=args.threads, device=device)
    frame = filter_latency_frame(rows)
    ratios = against_column(raw, *against)  # each raw latency over the raw `against` call's
    if ratios is not None:
        reference_ms = float((raw.latency_ms_median / ratios).iloc[0])  # that call's latency
        frame["x_against"] = (frame.latency_ms_median / reference_ms).round(3)
    print(f"\nthrough the {args.filters} filter (K = {args.oversample}: {args.oversample * args.grasps} grasps drawn "
          f"per call, the first {args.grasps} survivors kept; margin {args.filter_margin:g} mm, at least "
          f"{args.filter_min_points} point(s) between the fingers); draw_ms: the same draw unfiltered, "
          "filter_ms: the filter alone on its poses, x_draw = filter_ms / draw_ms, filter_share = filter_ms / the "
          "filtered call")
    print(frame.drop(columns="torch_threads").round(3).to_string(index=False))
    if ratios is None:
        print(f"x_against left out: {against[0]} T={against[1]} was not timed unfiltered in this run")
    for line in format_filter_costs(frame):
        print(line)
    return frame


def _print_breakdown(args: argparse.Namespace, methods: list[str] | None, budgets: tuple[int, ...],
                     observation: ObjectObservation, device: str) -> pd.DataFrame:
    """`--breakdown`: time the phases of one call per (method, T) and print them; the frame."""
    from grasp_bench.bench.runner.sampling_breakdown import breakdown_frame, breakdown_methods, format_breakdown

    parts = breakdown_frame(breakdown_methods(methods, budgets, observation, args.checkpoints, args.grasps, warmup=10,
                                              repeats=args.repeats, threads=args.threads, device=device))  # fmt: skip
    print(f"\nbreakdown of one call ({args.grasps} grasps, {args.threads} torch thread(s); ms, means over the calls "
          "between the quartiles of their wall time): encoder, "
          "network (its forward calls, and the backward of a gradient sampler), lie (Lie maps and projections, "
          "inside the network too), other (the rest); step_ms = (call - encoder) / T; mmacs_per_step: the "
          "network's multiply-adds per step; bare_matmul_ms: its matmul shapes alone, per step, timed beside "
          "each call; x_bare = step / bare")
    print(parts.drop(columns="torch_threads").round(3).to_string(index=False))
    for line in format_breakdown(parts):
        print(line)
    return parts
