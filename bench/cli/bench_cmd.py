"""`grasp-bench bench TARGET`: benchmarks of the harness itself (throughput, the simulator's
tolerance to pose error); each target is one entry in TARGETS, and methods add their own
(`bench encoder` is GraspMF's) through `grasp_bench.bench.core.extensions`."""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path


from grasp_bench.bench.core.atomic import atomic_path, check_writable
from grasp_bench.bench.cli import filter_bench_cmd, latency_cmd, train_step_cmd
from grasp_bench.bench.cli.extend import method_targets
from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.core.limits import positive_int
from grasp_bench.bench.core.paths import PACKAGE_ROOT
from grasp_bench.bench.core.renamed_options import add_renamed

_DATA = PACKAGE_ROOT / "tests" / "fixtures" / "acronym"  # present in a clone, not in a wheel
_MUG_H5 = _DATA / "grasps" / "Mug_10f6e09036350e92b3f21f1137c3c347_0.0002682457830986903.h5"


@dataclass(frozen=True)
class BenchTarget:
    """One `bench` sub-subcommand: `configure(parser)` adds options, `run(args)` returns 0."""

    help: str
    configure: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]


def _configure_sim(parser: argparse.ArgumentParser) -> None:
    grasps = parser.add_argument("--grasps", type=int, default=40, metavar="N",
                                 help="grasps simulated per measurement (default 40)")
    add_renamed(parser, "--n", grasps)
    parser.add_argument("--workers", type=int, default=None,
                        help="the 'all workers' count (default: os.cpu_count())")
    parser.add_argument("--h5", type=Path, default=_MUG_H5, help="ACRONYM file (default: Mug)")
    parser.add_argument("--mesh-root", type=Path, default=_DATA)
    parser.add_argument("--vhacd-resolution", type=int, default=None,
                        help="V-HACD resolution of the 'vhacd' column (default: SimConfig's; "
                             "1000000 agreed best with FleX)")
    from grasp_bench.bench.cli.evaluate_cmd import add_sim_option

    add_sim_option(parser)  # every column runs with these changes to the defaults


def _time(obj, grasps, config, workers) -> float:  # noqa: ANN001
    from grasp_bench.sim import evaluate_grasps

    start = time.perf_counter()
    evaluate_grasps(obj, grasps, config, workers=workers)
    return len(grasps) / (time.perf_counter() - start)


def _run_sim(args: argparse.Namespace) -> int:
    """Full-protocol trials per second (pool start-up included), in one run for fair ratios:
    the default config on one worker and on all, without the pre-check, and each other object
    representation (the exact mesh, a decimated copy, V-HACD) on all workers."""
    from grasp_bench.bench.cli.evaluate_cmd import read_h5_input
    from grasp_bench.sim import SimConfig, SimObject
    from grasp_bench.sim.config import parse_options
    from grasp_bench.sim.decomposition import prepare_collision
    from grasp_bench.sim.engine import full_trial_steps
    from grasp_bench.sim.procedural import cylinder_with_grasps

    if args.grasps < 1:
        raise GraspBenchError("--n must be >= 1")
    workers = args.workers or os.cpu_count() or 1
    mug, mug_grasps, _ = read_h5_input(args.h5, args.mesh_root)
    mesh, cyl_grasps = cylinder_with_grasps(args.grasps)
    # Half of the cylinder grasps are shifted 15 cm sideways: the pre-check rejects those
    # without simulating, which is what the with/without pre-check ratio measures.
    cyl_grasps[1::2, :3, 3] += cyl_grasps[1::2, :3, 1] * 0.15
    objects = [(mug.name, mug, mug_grasps[: args.grasps]),
               ("cylinder", SimObject.from_mesh(mesh, name="cylinder"), cyl_grasps)]
    default = SimConfig().replace(**parse_options(args.sim))
    without = default.replace(precheck=False)
    resolution = default.vhacd_resolution if args.vhacd_resolution is None else args.vhacd_resolution
    others = {name: default.replace(object_collision=name, vhacd_resolution=resolution)
              for name in ("mesh", "decimated", "vhacd") if name != default.object_collision}
    steps = full_trial_steps(default)
    print(f"trials/s, {args.grasps} grasps per cell, {workers} workers = all, pool start included, "
          f"default config {default.fingerprint()[:12]} (object as {default.object_collision!r})")
    header = f"{'object':<40} {'1 worker':>9} {'all':>9} {'all/1':>6} {'no check':>9} {'check/no':>8}"
    for name in others:
        header += f" {name:>9} {name[:5] + '/dflt':>10}"
    print(header + f" {'ms/trial':>9} {'us/step':>8}")
    for label, obj, grasps in objects:
        one = _time(obj, grasps, default, 1)
        many = _time(obj, grasps, default, workers)
        row = f"{label:<40} {one:9.1f} {many:9.1f} {many / one:6.2f}"
        unchecked = _time(obj, grasps, without, workers)
        row += f" {unchecked:9.1f} {many / unchecked:8.2f}"
        for config in others.values():
            prepare_collision(obj.vertices, obj.faces, config)  # cached: untimed
            rate = _time(obj, grasps, config, workers)
            row += f" {rate:9.1f} {rate / many:10.2f}"
        # Per-step cost if every trial ran all phases: a lower bound (failures stop early).
        print(row + f" {1e3 / one:9.1f} {1e6 / one / steps:8.0f}")
    print(f"a trial that runs every phase takes {steps} physics steps "
          f"({steps * default.time_step:.2f} s simulated at dt = {default.time_step:.5f} s); "
          "other columns: the object as its exact mesh, as that mesh decimated "
          f"(SimConfig.decimation_faces = {default.decimation_faces}, within "
          f"{default.decimation_max_distance * 1e3:g} mm) or as its cached V-HACD decomposition, "
          "each on all workers, and its rate over the default's")
    return 0


def _configure_labels(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--data", type=Path, default=None, help="dataset (default: embedded)")
    parser.add_argument("--split", default="id", help="split whose objects are simulated (default id)")
    parser.add_argument("--workers", type=positive_int, default=None, help="processes (default: all CPUs)")


def _run_labels(args: argparse.Namespace) -> int:
    """Re-simulate every labelled candidate of a split in one pool: trials/s, and whether the
    stored labels come back (they do when the dataset was built with the current defaults)."""
    import numpy as np

    from grasp_bench.bench.data import load_manifest, read_grasp_file
    from grasp_bench.bench.runner.objects import load_bench_object
    from grasp_bench.sim import SimConfig
    from grasp_bench.sim.evaluate import evaluate_objects

    manifest = load_manifest(args.data)
    if args.split not in manifest.split_names():
        raise GraspBenchError(f"no split {args.split!r} (splits: {', '.join(manifest.split_names())})")
    if args.workers is not None and args.workers < 1:
        raise GraspBenchError("--workers must be >= 1")
    files = [read_grasp_file(path, manifest.mesh_root) for path in manifest.files(args.split)]
    # The sweep's own object loading, so the trials are those a sweep would simulate.
    batches = [(load_bench_object(f, args.split).sim_object, f.transforms) for f in files]
    config = SimConfig()
    start = time.perf_counter()
    verdicts = evaluate_objects(batches, config, workers=args.workers)
    seconds = time.perf_counter() - start
    n = sum(len(v) for v in verdicts)
    same = sum(int((np.array([x.success for x in v]) == f.success).sum())
               for v, f in zip(verdicts, files))
    labelled_with = manifest.data.get("build", {}).get("simulator", "?")
    print(f"{len(files)} {args.split} objects, {n} labelled candidates, config "
          f"{config.fingerprint()[:12]}, verdicts {config.verdict_fingerprint()[:12]} "
          f"(dataset labelled with {labelled_with[:12]})")
    print(f"{n / seconds:.1f} trials/s ({seconds:.1f} s, pre-check and pool start included); "
          f"verdict equals the stored label for {same}/{n} candidates")
    return 0


def _configure_tolerance(parser: argparse.ArgumentParser) -> None:
    from grasp_bench.bench.calibration.tolerance import DEFAULT_LEVELS

    parser.add_argument("--data", type=Path, default=None, help="dataset (default: embedded)")
    parser.add_argument("--split", default="id", help="split whose positives are perturbed (default id)")
    parser.add_argument("--objects", type=positive_int, default=None, help="first K objects of the split (default: all)")
    parser.add_argument("--grasps", type=positive_int, default=24, help="grasps drawn per object from its positives, the same at every level (default 24)")
    parser.add_argument("--levels", default=DEFAULT_LEVELS,
                        help=f"comma-separated CM:DEG RMS centre and rotation errors (default {DEFAULT_LEVELS})")
    parser.add_argument("--seed", type=int, default=0, help="seed of the positives drawn and their perturbations")
    parser.add_argument("--workers", type=positive_int, default=None, help="processes (default: all CPUs)")
    parser.add_argument("--out", type=Path, default=None, help="also write the table as CSV")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _run_tolerance(args: argparse.Namespace) -> int:
    """The simulator's success rate on ground-truth positives under known pose errors
    (`bench.calibration.tolerance`): which nearest-positive errors a sampler can afford."""
    from grasp_bench.bench.data import load_manifest, read_grasp_file
    from grasp_bench.bench.runner.objects import load_bench_object
    from grasp_bench.bench.calibration.tolerance import parse_levels, tolerance_table
    from grasp_bench.sim import SimConfig

    levels = parse_levels(args.levels)
    if args.out is not None:
        check_writable(args.out)  # before simulating, not after
    manifest = load_manifest(args.data)
    if args.split not in manifest.split_names():
        raise GraspBenchError(f"no split {args.split!r} (splits: {', '.join(manifest.split_names())})")
    if (args.workers is not None and args.workers < 1) or (args.objects is not None and args.objects < 1):
        raise GraspBenchError("--workers and --objects must be >= 1")
    paths = manifest.files(args.split)[: args.objects]
    objects = [load_bench_object(read_grasp_file(path, manifest.mesh_root), args.split) for path in paths]
    config = SimConfig()
    table = tolerance_table(objects, levels, args.grasps, args.seed, config, args.workers, not args.no_progress)
    print(f"{len(objects)} {args.split} objects x {args.grasps} positives per level, seed {args.seed}, "
          f"config {config.fingerprint()[:12]}; RMS errors about the grasp centre")
    print(table.to_string(index=False, float_format=lambda x: f"{x:.3f}"))
    if args.out is not None:
        with atomic_path(args.out) as tmp:
            table.to_csv(tmp, index=False)
        print(f"wrote {args.out}")
    return 0


def _configure_memorisation(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("method", help="a registered learned method")
    parser.add_argument("--checkpoint", type=Path, default=None,
                        help="checkpoint file (default: the method's shipped checkpoint)")
    parser.add_argument("--data", type=Path, default=None, help="dataset (default: embedded)")
    parser.add_argument("--objects", default=None,
                        help="comma-separated train object ids or prefixes (default: all)")
    parser.add_argument("--samples", type=positive_int, default=3, help="fresh samples per object (default 3)")
    parser.add_argument("--T", type=positive_int, default=None, help="budget (default: the native one)")
    parser.add_argument("--grasps", type=positive_int, default=100, help="grasps sampled per cloud (default 100)")
    parser.add_argument("--threads", type=positive_int, default=1, help="torch threads (default 1)")
    parser.add_argument("--out", type=Path, default=None, help="CSV of the table")


def _run_memorisation(args: argparse.Namespace) -> int:
    """Per training object: the within share on its stored cloud, on fresh samples, the ratio."""
    import csv

    from grasp_bench.bench.core import registry
    from grasp_bench.bench.core.atomic import atomic_path, check_writable
    from grasp_bench.bench.calibration.memorisation import memorisation_rows
    from grasp_bench.bench.core.threads import pinned_threads

    if args.samples < 1 or args.grasps < 1 or args.threads < 1 or (args.T is not None and args.T < 1):
        raise GraspBenchError("--samples, --grasps, --threads and --T must be >= 1")
    if args.out is not None:
        check_writable(args.out)
    cls = registry.load_class(args.method)
    if cls.is_reference or cls.ignores_budget:
        raise GraspBenchError(f"{args.method!r} is not a learned method; nothing to memorise")
    sampler = cls.load(registry.checkpoint_for(cls, args.checkpoint))
    objects = [o.strip() for o in args.objects.split(",") if o.strip()] if args.objects else None
    with pinned_threads(args.threads):
        rows = memorisation_rows(sampler, args.data, objects, args.samples, args.T, args.grasps)
    T = args.T or cls.native_T
    print(f"{args.method} T={T}: share of {args.grasps} samples within 20 deg and 2 cm of a "
          f"stored positive, stored cloud against {args.samples} fresh surface samples")
    print(f"{'object':<24} {'stored':>7} {'fresh':>7} {'ratio':>6}  fresh samples")
    for row in rows:
        print(f"{row.object_id:<24} {row.stored:7.3f} {row.fresh_mean:7.3f} {row.ratio:6.2f}  "
              + " ".join(f"{f:.3f}" for f in row.fresh))
    ratios = [r.ratio for r in rows if r.stored > 0]
    if ratios:
        print(f"ratio fresh/stored: min {min(ratios):.2f}, mean {sum(ratios) / len(ratios):.2f} "
              f"over {len(ratios)} objects")
    if args.out is not None:
        with atomic_path(args.out) as tmp, open(tmp, "w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(["object", "T", "stored", "fresh", "ratio"]
                            + [f"fresh_{k}" for k in range(args.samples)])
            for row in rows:
                writer.writerow([row.object_id, T, row.stored, row.fresh_mean, row.ratio, *row.fresh])
    return 0


TARGETS: dict[str, BenchTarget] = {
    "sim": BenchTarget("simulator trials per second (Mug and a procedural cylinder)",
                       _configure_sim, _run_sim),
    "labels": BenchTarget("re-simulate a split's labelled candidates: trials/s, labels reproduced",
                          _configure_labels, _run_labels),
    "latency": BenchTarget("sampler latency per method and budget T, with ratios",
                           latency_cmd.configure, latency_cmd.run),
    "tolerance": BenchTarget("simulator success rate on ground-truth positives under known pose errors",
                             _configure_tolerance, _run_tolerance),
    "memorisation": BenchTarget("within share on fresh samples of training objects vs their stored clouds",
                                _configure_memorisation, _run_memorisation),
    "filter": BenchTarget("cloud filter: false rejections of stored positives by margin, and its cost",
                          filter_bench_cmd.configure, filter_bench_cmd.run),
    "train-step": BenchTarget("ms per training step per method: data, encoder, head, loss, backward, optimiser",
                              train_step_cmd.configure, train_step_cmd.run),
}


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("bench", help="benchmarks of the harness itself",
                                   description="Measure one part of the harness: its throughput, or "
                                               "the simulator's tolerance to pose error.")
    targets = parser.add_subparsers(dest="target", metavar="TARGET")
    for name, target in {**TARGETS, **method_targets("bench", TARGETS)}.items():
        sub = targets.add_parser(name, help=target.help, description=target.help)
        target.configure(sub)
        sub.set_defaults(func=target.run)
    parser.set_defaults(func=lambda args: _missing_target(parser))


def _missing_target(parser: argparse.ArgumentParser) -> int:
    parser.print_help()
    return 2
