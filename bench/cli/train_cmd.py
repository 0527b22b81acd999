"""`grasp-bench train METHOD`: train a method's weights on a dataset (resumable)."""

from __future__ import annotations

import argparse
from pathlib import Path

from grasp_bench.bench import registry
from grasp_bench.bench.errors import GraspBenchError
from grasp_bench.bench.interface import TrainOptions
from grasp_bench.bench.paths import checkpoint_dir


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "train",
        help="train a method's checkpoint",
        description="Train METHOD on the dataset's train split and write its checkpoint. "
        "Training saves its state as it goes; rerunning the same command resumes it.",
    )
    parser.add_argument("method", help="registered method name, e.g. graspmf")
    parser.add_argument("--data", type=Path, default=None, help="dataset folder (default: the embedded dataset)")
    parser.add_argument("--out", type=Path, default=None,
                        help="checkpoint file (default: the shipped checkpoint of the method)")
    parser.add_argument("--steps", type=int, default=None, help="optimisation steps (default: the shipped config)")
    parser.add_argument("--seed", type=int, default=0, help="training seed (default: 0)")
    parser.add_argument("--fresh", action="store_true", help="start over instead of resuming")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    cls = registry.load_class(args.method)
    if not cls.is_trainable():
        raise GraspBenchError(f"method {args.method!r} has no trainer (it needs no weights)")
    if args.steps is not None and args.steps < 1:
        raise GraspBenchError("--steps must be positive")
    out = args.out or checkpoint_dir() / (cls.checkpoint_file or f"{cls.name}.pt")
    options = TrainOptions(out=out, data=args.data, steps=args.steps, seed=args.seed,
                           resume=not args.fresh, progress=not args.no_progress)  # fmt: skip
    path = cls.train(options)
    print(f"checkpoint written: {path}")
    return 0
