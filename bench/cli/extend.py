"""The CLI side of method-declared commands (`grasp_bench.bench.core.extensions`): the extensions of
one host command, checked against the targets the host defines itself."""

from __future__ import annotations

from collections.abc import Collection

from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.core.extensions import CommandExtension, command_extensions


def method_targets(host: str, own: Collection[str] = ()) -> dict[str, CommandExtension]:
    """The installed extensions of `host` by name; one that reuses a name of `own` is an error."""
    found = command_extensions(host)
    clash = sorted(set(found) & set(own))
    if clash:
        raise GraspBenchError(f"'{host} {clash[0]}' is built in; a method cannot declare it again")
    return found
