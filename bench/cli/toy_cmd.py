"""`grasp-bench toy ...`: small self-contained experiments (`toy seam`: GraspMF's SO(3) seam)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text}")
    return value


def register(subparsers: Any) -> None:
    """Adds `toy` with its own subcommands to the top-level subparsers."""
    parser = subparsers.add_parser("toy", help="run a small toy experiment")
    toys = parser.add_subparsers(dest="toy", metavar="TOY")
    seam = toys.add_parser(
        "seam",
        help="SO(3) baseball-seam toy: Flow Matching vs MeanFlow at T in {1,2,3,5,10,50}",
        description="Train an FM and a MeanFlow MLP on the SO(3) seam distribution and score "
        "their samples at each step budget; writes seam.csv and seam.png.",
    )
    seam.add_argument("--out", type=Path, default=Path("runs/toy_seam"), help="output folder")
    seam.add_argument("--steps", type=_positive_int, default=3000, help="training steps per model")
    seam.add_argument("--seed", type=int, default=0, help="random seed")
    seam.add_argument(
        "--samples", type=_positive_int, default=2000, help="samples per model and budget"
    )
    seam.set_defaults(func=run)
    def show_help(_: argparse.Namespace) -> int:
        parser.print_help()
        return 2

    parser.set_defaults(func=show_help)


def run(args: argparse.Namespace) -> int:
    """Runs the seam experiment and prints its table."""
    import torch

    from grasp_bench.bench.atomic import check_out_file, make_out_dir
    from grasp_bench.methods.graspmf.toy_seam import run_seam_experiment

    make_out_dir(args.out)  # before training, not after
    for name in ("seam.csv", "seam.png"):
        check_out_file(args.out / name)
    torch.set_num_threads(1)
    rows = run_seam_experiment(args.out, steps=args.steps, seed=args.seed, num_samples=args.samples)
    print(f"{'model':<9} {'T':>3} {'within10deg':>11} {'mean_deg':>9} {'coverage':>9} {'ks':>7}")
    for r in rows:
        print(f"{r.model:<9} {r.T:>3} {r.within10deg:>11.3f} {r.mean_deg:>9.2f} {r.coverage:>9.2f} {r.ks:>7.3f}")
    print(f"wrote {args.out / 'seam.csv'} and {args.out / 'seam.png'}")
    return 0
