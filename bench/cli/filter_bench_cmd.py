"""`grasp-bench bench filter`: the cloud filter's false rejections of stored positives at several
margins (full clouds and single views) and its cost per 400 grasps (docs/filter.md)."""

from __future__ import annotations

import argparse
from pathlib import Path

from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.core.limits import positive_int

__all__ = ["configure", "run"]


def configure(parser: argparse.ArgumentParser) -> None:
    from grasp_bench.bench.cli.sweep_cmd import _ints, _names, comma_separated
    from grasp_bench.bench.core.observation import DEFAULT_VIEWS

    parser.add_argument("--data", type=Path, default=None, help="dataset (default: embedded)")
    parser.add_argument("--split", dest="splits", type=_names, default=("train",),
                        help="comma-separated splits whose positives are read (default: train)")
    parser.add_argument("--objects", type=positive_int, default=None, help="first K objects of each split")
    parser.add_argument("--views", type=int, default=DEFAULT_VIEWS,
                        help=f"single views per object, as --observation partial shows (default: {DEFAULT_VIEWS})")
    parser.add_argument("--margins", type=comma_separated(float, "number"), default=(0.0, 0.5, 1.0, 1.5, 2.0, 4.0, 6.0),
                        help="collision margins in mm (default: 0,0.5,1,1.5,2,4,6)")
    parser.add_argument("--min-points", type=_ints, default=(1, 2, 5, 10),
                        help="empty-check point counts (default: 1,2,5,10)")
    parser.add_argument("--out", type=Path, default=None, help="CSV of the margin table")


def run(args: argparse.Namespace) -> int:
    from grasp_bench.bench.calibration.filter_check import filter_check, filter_cost_ms
    from grasp_bench.bench.core.atomic import atomic_path, check_writable
    from grasp_bench.bench.core.filter_settings import DEFAULT_MARGIN_M, DEFAULT_MIN_POINTS

    if args.views < 0 or min(args.margins) < 0 or min(args.min_points) < 1:
        raise GraspBenchError("--views and --margins must be >= 0 and --min-points >= 1")
    if args.out is not None:
        check_writable(args.out)
    check = filter_check(args.data, args.splits, args.margins, args.min_points, args.views, args.objects)
    if check.margins.empty:
        raise GraspBenchError(f"no stored positives in split(s) {', '.join(args.splits)}")
    cost = filter_cost_ms(args.data, args.splits[0])
    print(f"false rejections of the stored positives of {check.objects} objects ({', '.join(args.splits)}), "
          f"% of the positives each check drops; empty at {DEFAULT_MIN_POINTS} point(s)")
    print(check.margins.to_string(index=False))
    print("\nempty check alone, by the fewest closing-region points it lets through:")
    print(check.min_points.to_string(index=False))
    print(f"\ncost: {cost.median_ms:.1f} ms per 400 grasps against a 1024-point cloud (both checks, margin "
          f"{1e3 * DEFAULT_MARGIN_M:g} mm; median of {cost.repeats}, IQR {cost.iqr_ms:.1f} ms)")
    if args.out is not None:
        with atomic_path(args.out) as tmp:
            check.margins.to_csv(tmp, index=False)
    return 0
