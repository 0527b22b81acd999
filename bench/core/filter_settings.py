"""The cloud filter's vocabulary and defaults (`--filter`, `--filter-margin`,
`--filter-min-points`), apart from its geometry in `sim.cloud_filter` so that the command line
can name them without loading the simulator.

The defaults were read off the false rejections of stored positives (`grasp-bench bench filter`,
docs/filter.md), never tuned on success rates.
"""

from __future__ import annotations

from grasp_bench.bench.core.errors import GraspBenchError, did_you_mean

__all__ = ["CHECKS", "FILTERS", "NO_FILTER", "DEFAULT_MARGIN_M", "DEFAULT_MIN_POINTS", "parse_filter"]

CHECKS = ("collision", "empty")
FILTERS: dict[str, tuple[str, ...]] = {"collision": ("collision",), "empty": ("empty",), "cloud": CHECKS}
"""`--filter` names -> the checks they run: `cloud` is both."""
NO_FILTER = "none"

DEFAULT_MARGIN_M = 0.0015
"""Growth of the hand's hulls (m) for `collision`: the largest margin measured whose false
rejections of the `train` split's stored positives stay within 10 % on full clouds (9.0 %; 2 mm
gave 11.5 %)."""
DEFAULT_MIN_POINTS = 1
"""Fewest cloud points in the closing region for `empty`: any point at all, which drops no
full-cloud positive of the `train` split."""


def parse_filter(name: str) -> tuple[str, ...]:
    """The checks of `--filter NAME` (`none`: no check), or a one-line error with the closest name."""
    if name == NO_FILTER:
        return ()
    if name not in FILTERS:
        known = [NO_FILTER, *FILTERS]
        raise GraspBenchError(f"unknown filter {name!r}.{did_you_mean(name, known)} "
                              f"Known filters: {', '.join(known)}")
    return FILTERS[name]
