"""`grasp-bench predict`: grasps for a user's own point cloud, in the cloud's frame.

The cloud may sit anywhere and in any orientation (e.g. a segmented depth-camera cloud in the
camera frame): every learned method centres the cloud itself and was trained on objects in
random orientations, so the poses come back in the frame the cloud was given in.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from grasp_bench.bench.core.devices import add_device_argument
from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.core.limits import MAX_PREDICT_GRASPS, bounded_int
from grasp_bench.bench.core.renamed_options import add_renamed

if TYPE_CHECKING:
    from grasp_bench.sim.cloud_filter import CloudFilter


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "predict",
        help="sample grasps for your own point cloud",
        description="Sample grasps with METHOD for the object in a point-cloud file (.npy, .ply or "
        ".xyz; metres; columns past x, y, z ignored) and write them as an (n, 4, 4) .npy of "
        "ACRONYM Franka-hand poses (origin at the hand base, +z approach, fingers along +-x) in "
        "the cloud's frame. Nothing is simulated: the object's mesh is unknown.",
    )
    parser.add_argument("--method", required=True, help="registered method name, e.g. graspmf")
    parser.add_argument("--cloud", type=Path, required=True, help="point cloud file (.npy, .ply, .xyz)")
    grasps = parser.add_argument("--grasps", type=bounded_int(MAX_PREDICT_GRASPS, "sampled in one batch; "
                                                           "run several --seed values for more"),
                                 default=100, metavar="N",
                                 help=f"grasps to sample, at most {MAX_PREDICT_GRASPS} (default: 100)")
    add_renamed(parser, "--n", grasps)
    parser.add_argument("--T", type=int, default=None, help="step budget (default: the method's native T)")
    parser.add_argument("--seed", type=int, default=0, help="sampling seed (default: 0)")
    parser.add_argument("--out", type=Path, default=Path("grasps.npy"), help="output .npy (default: grasps.npy)")
    parser.add_argument("--rrd", type=Path, default=None, help="also write a rerun recording of cloud and grasps")
    parser.add_argument("--checkpoint", type=Path, default=None,
                        help="checkpoint file (default: the method's shipped checkpoint)")
    from grasp_bench.bench.cli.filter_options import add_filter_arguments

    add_filter_arguments(parser, many=False)
    add_device_argument(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from grasp_bench.bench.core import registry
    from grasp_bench.bench.core.atomic import atomic_path, check_out_file, check_writable
    from grasp_bench.bench.core.cloud_file import read_cloud, units_warning
    from grasp_bench.bench.core.devices import resolve_device, synchronize
    from grasp_bench.bench.core.interface import ObjectObservation

    if args.grasps < 1 or (args.T is not None and args.T < 1) or args.seed < 0:
        raise GraspBenchError("--grasps and --T must be positive and --seed >= 0")
    check = _cloud_filter(args)
    if args.out.suffix != ".npy":
        raise GraspBenchError(f"--out must name a .npy file, got {args.out}")
    check_writable(args.out)  # before sampling, not after
    if args.rrd is not None:
        check_out_file(args.rrd)
    cls = registry.load_class(args.method)
    cloud = read_cloud(args.cloud)
    if (warning := units_warning(cloud)) is not None:
        print(f"grasp-bench: warning: {warning}", file=sys.stderr)
    checkpoint = registry.checkpoint_for(cls, args.checkpoint)
    device = resolve_device(args.device)
    sampler = cls.load(checkpoint, device=device)
    T = args.T or cls.native_T
    started = time.perf_counter()
    drawn = args.grasps * (args.oversample if check is not None else 1)
    with sampler.grad_mode():
        result = sampler.sample(sampler.encode(ObjectObservation(args.cloud.stem, cloud)), n=drawn, T=T,
                                seed=args.seed)  # fmt: skip
    synchronize()
    poses = result.poses
    if poses.shape != (drawn, 4, 4):
        raise GraspBenchError(f"{args.method} returned poses of shape {poses.shape}, expected ({drawn}, 4, 4)")
    if check is not None:  # the first --grasps survivors, in the sampler's order
        keep = check.keep(poses, cloud)
        poses = poses[keep][: args.grasps]
    elapsed_ms = (time.perf_counter() - started) * 1e3
    with atomic_path(args.out) as tmp, open(tmp, "wb") as f:
        np.save(f, poses)
    finite = int(np.isfinite(poses).all(axis=(1, 2)).sum())
    kept = "" if check is None else (f", {args.filters} filter: {int(keep.sum())} of {drawn} drawn passed"
                                     + ("" if len(poses) == args.grasps else f", only {len(poses)} written"))
    print(f"{args.method}: {len(poses)} grasps at T={T} (NFE {result.nfe}) from {len(cloud)} points in "
          f"{elapsed_ms:.0f} ms on {device}{'' if finite == len(poses) else f', {len(poses) - finite} not finite'}"
          f"{kept} -> {args.out}")  # fmt: skip
    if args.rrd is not None:
        from grasp_bench.reports.recording import UNSCORED_RGB, log_cloud, log_grasp_markers, open_recording

        rec = open_recording(args.rrd)
        log_cloud(rec, "cloud", cloud)
        log_grasp_markers(rec, f"grasps/{args.method}", poses, UNSCORED_RGB)
        rec.flush()
        print(f"recording: {args.rrd} (open with `rerun {args.rrd}`)")
    return 0


def _cloud_filter(args: argparse.Namespace) -> CloudFilter | None:
    """The filter `--filter` asks for (None: none), its arguments checked in one line each."""
    from grasp_bench.bench.cli.filter_options import cloud_filter_from_args

    return cloud_filter_from_args(args, MAX_PREDICT_GRASPS, f"the {MAX_PREDICT_GRASPS} --grasps allows")
