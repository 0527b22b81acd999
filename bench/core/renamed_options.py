"""Old spellings of renamed command-line options, accepted for one release with a warning (the
CLI's commands and the commands a method adds, `bench/core/extensions.py`, share it).

The vocabulary every command shares: `--grasps N` counts sampled (or drawn) grasps, a file of
poses is `--poses FILE`. An option renamed to fit it keeps its old spelling for one release:
hidden from `--help`, parsed exactly as the new one, and announced in one line
(`grasp-bench: warning: --n is deprecated ...; use --grasps`) when used.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

__all__ = ["add_renamed", "deprecation_message"]


def deprecation_message(old: str, new: str) -> str:
    """The one-line warning that an old option spelling prints."""
    return f"{old} is deprecated and will be removed in the next release; use {new}"


class _RenamedOption(argparse.Action):
    """Stores into the new option's destination and warns that the spelling is old."""

    def __init__(self, option_strings: list[str], dest: str, new: str, **kwargs: Any) -> None:
        super().__init__(option_strings, dest, **kwargs)
        self.new = new

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: Any, option_string: str | None = None) -> None:
        # Printed while parsing: the command's own warning filter is not in place yet, and the
        # warning must not wait for hours of work.
        print(f"grasp-bench: warning: {deprecation_message(option_string or '', self.new)}", file=sys.stderr)
        setattr(namespace, self.dest, values)


def add_renamed(container: argparse._ActionsContainer, old: str, new: argparse.Action) -> None:
    """Accept `old` as a deprecated spelling of the option `new` (an action of the same parser,
    or of one of its groups): same destination, type, choices and number of values, no default
    of its own (the new option's stands), hidden from `--help`."""
    container.add_argument(old, dest=new.dest, type=new.type, choices=new.choices, nargs=new.nargs,
                           metavar=new.metavar, default=argparse.SUPPRESS, help=argparse.SUPPRESS,
                           action=_RenamedOption, new=new.option_strings[0])
