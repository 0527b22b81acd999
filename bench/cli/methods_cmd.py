"""`grasp-bench methods`: the registered samplers and whether their checkpoints are found."""

from __future__ import annotations

import argparse
from pathlib import Path

from grasp_bench.bench.core import registry
from grasp_bench.bench.core.paths import checkpoint_dir


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "methods",
        help="list registered methods",
        description="List every method registered in the `grasp_bench.methods` entry-point group: "
        "its distribution, native budget T, network evaluations per step, and whether its "
        "checkpoint is found.",
    )
    parser.add_argument(
        "--checkpoints",
        type=Path,
        default=None,
        help=f"checkpoint directory (default: $GRASP_BENCH_CHECKPOINTS or {checkpoint_dir()})",
    )
    parser.set_defaults(func=run)


def _row(entry: registry.MethodEntry, directory: Path | None) -> list[str]:
    try:
        cls = entry.load()
    except Exception as exc:  # noqa: BLE001 - a broken plugin must not hide the others
        return [entry.name, entry.distribution, "?", "?", f"failed to load: {exc}", ""]
    if not cls.needs_checkpoint:
        status = "not needed"
    else:
        status = "found" if registry.find_checkpoint(cls, directory) else "missing"
    return [entry.name, entry.distribution, str(cls.native_T), str(cls.nfe_per_step), status, cls.description]


def run(args: argparse.Namespace) -> int:
    header = ["name", "distribution", "native T", "NFE/step", "checkpoint", "description"]
    rows = [_row(entry, args.checkpoints) for entry in registry.discover().values()]
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    for r in [header, ["-" * w for w in widths], *rows]:
        print("  ".join(cell.ljust(w) for cell, w in zip(r, widths)).rstrip())
    return 0
