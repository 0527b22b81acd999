"""Commands a method adds to the CLI: the seam toy, the encoder bench, or your own.

The CLI wires every room together but knows no particular method. A method that brings an
experiment of its own declares it in the entry-point group `grasp_bench.commands`; the value is
a sequence of `CommandExtension`, each one sub-subcommand of an existing command (`toy` or
`bench`):

    [project.entry-points."grasp_bench.commands"]
    graspmf = "grasp_bench.methods.graspmf.commands:COMMANDS"

`grasp-bench toy seam` and `grasp-bench bench encoder` are GraspMF's. Entry points are read
from the installed metadata, so a new one needs `pip install -e .` again.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass
from importlib import metadata

from grasp_bench.bench.core.errors import GraspBenchError

GROUP = "grasp_bench.commands"
HOSTS = ("toy", "bench")  # the commands that take extensions

__all__ = ["GROUP", "HOSTS", "CommandExtension", "command_extensions"]


@dataclass(frozen=True)
class CommandExtension:
    """One sub-subcommand: `grasp-bench HOST NAME`, with `configure(parser)` adding its options
    and `run(args)` returning the exit status. Modules that declare one import torch and the
    method's code inside `run`, so that `--help` stays fast."""

    host: str
    name: str
    help: str
    configure: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]


def command_extensions(host: str) -> dict[str, CommandExtension]:
    """The extensions of command `host` from every installed distribution, by name.

    Raises:
        GraspBenchError: an entry point that is not a sequence of `CommandExtension`, one for a
            command that takes none, or two extensions with one name.
    """
    found: dict[str, tuple[str, CommandExtension]] = {}
    for ep in metadata.entry_points(group=GROUP):
        extensions = ep.load()
        if not all(isinstance(e, CommandExtension) for e in extensions):
            raise GraspBenchError(f"entry point {ep.name!r} ({ep.value}) is not a sequence of "
                                  "CommandExtension")
        for ext in extensions:
            if ext.host not in HOSTS:
                raise GraspBenchError(f"{ep.value}: {ext.host!r} takes no extensions "
                                      f"(one of {', '.join(HOSTS)})")
            if ext.host != host:
                continue
            if ext.name in found and found[ext.name][1] != ext:
                raise GraspBenchError(f"'{host} {ext.name}' is declared twice: by "
                                      f"{found[ext.name][0]} and {ep.value}")
            found[ext.name] = (ep.value, ext)
    return {name: ext for name, (_, ext) in sorted(found.items())}
