"""`grasp-bench evaluate`: simulate grasps and, when labels are known, report agreement."""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

from grasp_bench.bench.core.atomic import atomic_path, check_out_dir, check_writable, reserve_space
from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.core.renamed_options import add_renamed
from grasp_bench.sim.config import OBJECT_COLLISIONS, SimConfig, parse_options
from grasp_bench.bench.calibration.flex.agreement import POOLS

_FOLDER_FILES = ("trials.csv", "per_object.csv", "per_category.csv")  # what --acronym --out writes
_CSV_ROW_BYTES = 64  # an upper bound of one verdict row (index, success, reason, label)


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "evaluate",
        help="simulate grasps on an object and report the success rate",
        description=(
            "Simulate grasps with the PyBullet protocol (sim/). Either an ACRONYM grasp file "
            "(--h5 with --mesh-root; its FleX labels, if any, are compared with the simulated "
            "outcomes), whole ACRONYM folders (--acronym: agreement per object, per category "
            "and pooled), or any mesh with an (n, 4, 4) .npy array of hand poses in the mesh "
            "frame (--mesh with --poses). The last line reports agreement with the labels when "
            "known: 'agreement: accuracy=... balanced=...'."
        ),
    )
    source = parser.add_argument_group("input (--h5, --acronym or --mesh)")
    source.add_argument("--h5", type=Path, help="ACRONYM grasp file")
    source.add_argument("--acronym", type=Path, nargs="+", metavar="DIR",
                        help="ACRONYM folders (grasps/*.h5 and the meshes they name)")
    source.add_argument("--mesh-root", type=Path, help="folder that the h5's object/file is under")
    source.add_argument("--mesh", type=Path, help="mesh file (any format trimesh reads)")
    source.add_argument("--scale", type=float, default=1.0, help="mesh scale to metres")
    poses = source.add_argument("--poses", type=Path, metavar="FILE",
                                help=".npy file with (n, 4, 4) grasp poses (with --mesh)")
    add_renamed(source, "--grasps", poses)
    parser.add_argument("--limit", type=int, default=None, help="simulate the first N grasps")
    folder = parser.add_argument_group("with --acronym")
    folder.add_argument("--per-object", type=int, default=100,
                        help="grasps drawn per object (default 100; 0 = the whole pool)")
    folder.add_argument("--pool", choices=POOLS, default="holdout",
                        help="draw from the grasps outside the calibration's tuning subset "
                             "(holdout, default), from the tuning subset, or from all")
    folder.add_argument("--stratify", action=argparse.BooleanOptionalAction, default=True,
                        help="equal numbers of FleX positives and negatives where both exist "
                             "(default on)")
    folder.add_argument("--seed", type=int, default=0, help="seed of the draw (default 0)")
    parser.add_argument("--out", type=Path, default=None,
                        help="CSV of verdicts (index,success,reason[,label]); with --acronym a "
                             "folder for trials.csv, per_object.csv and per_category.csv")
    parser.add_argument("--workers", type=int, default=None, help="processes (default: all CPUs)")
    parser.add_argument("--progress", action="store_true", help="show a progress bar")
    parser.add_argument("--object-collision", choices=OBJECT_COLLISIONS, default=None,
                        help="object collision shape (default: SimConfig's, "
                             f"{SimConfig.object_collision!r}): the exact mesh, a decimated copy "
                             "of it, or a cached V-HACD or CoACD decomposition")
    parser.add_argument("--vhacd-resolution", type=int, default=None,
                        help=f"V-HACD voxel resolution (default {SimConfig.vhacd_resolution}; "
                             "1000000 agreed best with FleX, see docs/simulator.md)")
    add_sim_option(parser)
    parser.set_defaults(func=run)


def add_sim_option(parser: argparse.ArgumentParser) -> None:
    """`--sim FIELD=VALUE` (repeatable): any SimConfig field, e.g. `--sim early_exit=true`."""
    parser.add_argument("--sim", action="append", default=[], metavar="FIELD=VALUE",
                        help="set a SimConfig field (JSON value: true, 0.02, null, pad); "
                             "repeatable; the config's fingerprint is printed")


def read_h5_input(h5: Path, mesh_root: Path):  # noqa: ANN201 - (SimObject, grasps, labels)
    """ACRONYM file -> (SimObject, (n, 4, 4) grasps, (n,) bool labels or None).

    Reads the file with the dataset's own reader (`bench.data.acronym.read_grasp_file`), so an
    ACRONYM download and a dataset's h5 files are checked the same way.
    """
    from grasp_bench.bench.calibration.flex.acronym_h5 import read_acronym_h5

    data = read_acronym_h5(h5, mesh_root)
    return data.obj, data.grasps, data.labels


def _read_npy_input(mesh: Path, scale: float, grasps_path: Path):  # noqa: ANN202
    from grasp_bench.sim import SimObject

    if not grasps_path.is_file():
        raise GraspBenchError(f"{grasps_path}: grasp file not found")
    try:
        grasps = np.load(grasps_path, allow_pickle=False)
    except ValueError as exc:
        raise GraspBenchError(f"{grasps_path}: not a numpy .npy array ({exc})") from exc
    return SimObject.from_mesh(mesh, scale=scale), grasps, None


def _collision_options(args: argparse.Namespace, sim_options: dict[str, object]) -> dict[str, object]:
    """The SimConfig changes that --object-collision and --vhacd-resolution ask for (none when
    they are not given, so `--sim object_collision=…` may set the field instead; `sim_options`
    are the parsed `--sim` changes, which must not set the same field)."""
    options: dict[str, object] = {}
    if args.object_collision is not None:
        options["object_collision"] = args.object_collision
    if args.vhacd_resolution is not None:
        options["vhacd_resolution"] = args.vhacd_resolution
    clash = sorted(set(options) & set(sim_options))
    if clash:
        raise GraspBenchError(f"--sim {clash[0]}=… repeats an option given on its own; give one")
    return options


def run(args: argparse.Namespace) -> int:
    from grasp_bench.sim import evaluate_grasps
    from grasp_bench.sim.agreement import Agreement

    sim_options = parse_options(args.sim)
    config = SimConfig().replace(**_collision_options(args, sim_options), **sim_options)
    if args.workers is not None and args.workers < 1:
        raise GraspBenchError("--workers must be >= 1")
    if args.acronym is not None:
        if args.h5 is not None or args.mesh is not None or args.poses is not None:
            raise GraspBenchError("give --acronym alone, without --h5, --mesh or --poses")
        return _run_folders(args, config)
    if args.h5 is not None:
        if args.mesh is not None or args.poses is not None:
            raise GraspBenchError("give either --h5/--mesh-root or --mesh/--poses, not both")
        if args.mesh_root is None:
            raise GraspBenchError("--h5 needs --mesh-root (the folder object/file is relative to)")
        obj, grasps, labels = read_h5_input(args.h5, args.mesh_root)
    elif args.mesh is not None and args.poses is not None:
        obj, grasps, labels = _read_npy_input(args.mesh, args.scale, args.poses)
    else:
        raise GraspBenchError("give --h5 FILE --mesh-root DIR, or --mesh FILE --poses FILE.npy")
    if args.limit is not None:
        if args.limit < 1:
            raise GraspBenchError("--limit must be >= 1")
        grasps = grasps[: args.limit]
        labels = None if labels is None else labels[: args.limit]
    def simulate() -> list:
        return evaluate_grasps(obj, grasps, config, workers=args.workers, progress=args.progress)

    if args.out is not None:
        check_writable(args.out)  # before simulating, not after
        verdicts = _simulate_into_csv(args.out, len(grasps), labels, simulate)
    else:
        verdicts = simulate()
    success = np.array([v.success for v in verdicts], dtype=bool)
    print(f"object: {obj.name}  grasps: {len(verdicts)}  config: {config.fingerprint()[:12]}")
    reasons: dict[str, int] = {}
    for verdict in verdicts:
        reasons[verdict.reason.value] = reasons.get(verdict.reason.value, 0) + 1
    print("reasons: " + ", ".join(f"{k}={n}" for k, n in sorted(reasons.items())))
    rate = float(success.mean()) if len(success) else float("nan")
    print(f"success rate: {rate:.3f} ({int(success.sum())}/{len(success)})")
    if labels is not None and len(labels):
        agreement = Agreement.of(success, labels)
        print(agreement.table())
        print(f"agreement: accuracy={agreement.accuracy:.2f} "
              f"balanced={agreement.balanced_accuracy:.2f}")
    sys.stdout.flush()
    return 0


def _run_folders(args: argparse.Namespace, config: SimConfig) -> int:
    """Agreement over whole ACRONYM folders: tables per object and category, then pooled."""
    from grasp_bench.bench.calibration.flex.agreement import (agreement_table, load_labelled_objects,
                                                pooled_agreement, sample_indices,
                                                simulate_agreement)

    if args.per_object < 0:
        raise GraspBenchError("--per-object must be >= 0 (0 = the whole pool)")
    if args.out is not None:
        check_out_dir(args.out)
        for name in _FOLDER_FILES:
            check_writable(args.out / name)  # before simulating, not after
    objects = load_labelled_objects(args.acronym)
    indices = [sample_indices(o.data.labels, args.per_object or None, args.pool, args.seed,
                              args.stratify) for o in objects]
    print(f"{len(objects)} objects, {sum(map(len, indices))} grasps from the {args.pool} pool, "
          f"config {config.fingerprint()[:12]}", flush=True)
    trials = simulate_agreement(objects, indices, config, args.workers, args.progress)
    tables = {"per_object": agreement_table(trials, "object"),
              "per_category": agreement_table(trials, "category")}
    pd_options = {"index": False, "float_format": lambda x: f"{x:.3f}"}
    for name, table in tables.items():
        print(f"\n{name.replace('_', ' ')}:")
        print(table.to_string(**pd_options))
    agreement = pooled_agreement(trials)
    print(f"\npooled ({agreement.n} grasps):\n{agreement.table()}")
    if args.out is not None:
        with atomic_path(args.out / "trials.csv") as tmp:
            trials.to_csv(tmp, index=False)
        for name, table in tables.items():
            with atomic_path(args.out / f"{name}.csv") as tmp:
                table.to_csv(tmp, index=False, float_format="%.4f")
    print(f"agreement: accuracy={agreement.accuracy:.3f} balanced={agreement.balanced_accuracy:.3f}")
    sys.stdout.flush()
    return 0


def _simulate_into_csv(path: Path, n: int, labels, simulate):  # noqa: ANN001, ANN202 - Verdicts
    """`simulate()`'s verdicts, written to the CSV at `path`, whose room on disk is reserved
    before simulating: a full disk is found at once, and once the simulation ran the rows fit."""
    try:
        with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(["index", "success", "reason"] + (["label"] if labels is not None else []))
            reserve_space(f, n * _CSV_ROW_BYTES, path)
            verdicts = simulate()
            for v in verdicts:
                row = [v.index, int(v.success), v.reason.value]
                writer.writerow(row + ([int(labels[v.index])] if labels is not None else []))
            f.truncate()  # to what was written: the reservation was an upper bound
    except OSError as exc:
        raise GraspBenchError(f"{path}: cannot write CSV ({exc.strerror or exc})") from exc
    return verdicts
