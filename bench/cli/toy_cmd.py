"""`grasp-bench toy NAME`: small self-contained experiments, each declared by the method it
belongs to (`toy seam` is GraspMF's) through `grasp_bench.bench.core.extensions`."""

from __future__ import annotations

import argparse
from typing import Any

from grasp_bench.bench.cli.extend import method_targets


def register(subparsers: Any) -> None:
    """Adds `toy` with one subcommand per installed toy extension to the top-level subparsers."""
    parser = subparsers.add_parser("toy", help="run a small toy experiment")
    toys = parser.add_subparsers(dest="toy", metavar="TOY")
    for name, toy in method_targets("toy").items():
        sub = toys.add_parser(name, help=toy.help, description=toy.help)
        toy.configure(sub)
        sub.set_defaults(func=toy.run)

    def show_help(_: argparse.Namespace) -> int:
        parser.print_help()
        return 2

    parser.set_defaults(func=show_help)
