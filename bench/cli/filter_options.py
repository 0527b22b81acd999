"""The cloud filter's command-line options (`--filter`, `--oversample`, `--filter-margin`,
`--filter-min-points`), shared by `sweep`, `predict` and `bench latency`, and the filter they
ask for, each argument checked in one line (docs/filter.md)."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from grasp_bench.bench.cli.sweep_cmd import _names, int_or_text
from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.core.filter_settings import DEFAULT_MARGIN_M, DEFAULT_MIN_POINTS, parse_filter

if TYPE_CHECKING:
    from grasp_bench.sim.cloud_filter import CloudFilter

__all__ = ["add_filter_arguments", "cloud_filter_from_args"]


def add_filter_arguments(parser: argparse.ArgumentParser, many: bool, purpose: str | None = None) -> None:
    """Add the four filter options to `parser`.

    Args:
        many: `--filter` takes a comma-separated list (a sweep's rows), else one name.
        purpose: what the command does with the filter, said first in `--filter`'s help
            (default: dropping the grasps the observed cloud rules out).
    """
    purpose = purpose or "drop grasps the observed cloud rules out"
    parser.add_argument("--filter", dest="filters", type=_names if many else str,
                        default=("none",) if many else "none",
                        help=f"{purpose} (docs/filter.md): collision (the open hand or its approach within "
                             "--filter-margin of a cloud point), empty (fewer than --filter-min-points points "
                             "between the fingers), cloud (both) or none"
                             + (", comma-separated for several rows of jobs" if many else "") + " (default: none)")
    parser.add_argument("--oversample", type=int_or_text, default=4, metavar="K",
                        help="with a filter, the method draws K x --grasps grasps and the first "
                             "--grasps survivors are kept (default: 4)")
    parser.add_argument("--filter-margin", type=float, default=1e3 * DEFAULT_MARGIN_M, metavar="MM",
                        help=f"growth of the hand for the collision check, mm (default: {1e3 * DEFAULT_MARGIN_M:g})")
    parser.add_argument("--filter-min-points", type=int_or_text, default=DEFAULT_MIN_POINTS, metavar="M",
                        help=f"fewest cloud points between the fingers for the empty check (default: "
                             f"{DEFAULT_MIN_POINTS})")


def cloud_filter_from_args(args: argparse.Namespace, ceiling: int, limit: str) -> CloudFilter | None:
    """The filter one `--filter NAME` asks for (None: `none`), for a command that draws
    `--oversample` x `--grasps` grasps in one call.

    Args:
        ceiling: the most grasps one call may draw; `limit` names it in the error ("the 10000
            --grasps allows").

    Raises:
        GraspBenchError: an unknown filter name, K not an integer >= 1, or K x N over `ceiling`.
    """
    checks = parse_filter(args.filters)
    if isinstance(args.oversample, bool) or not isinstance(args.oversample, int) or args.oversample < 1:
        raise GraspBenchError(f"--oversample must be an integer >= 1, got {args.oversample!r}")
    if not checks:
        return None
    if args.oversample * args.grasps > ceiling:
        raise GraspBenchError(f"--oversample {args.oversample} x --grasps {args.grasps} = "
                              f"{args.oversample * args.grasps} grasps drawn, more than {limit}; lower either")
    from grasp_bench.sim.cloud_filter import CloudFilter  # the geometry, only once a filter is asked for
    from grasp_bench.sim.config import SimConfig

    return CloudFilter(checks, args.filter_margin / 1e3, args.filter_min_points, SimConfig().pregrasp_offset)
