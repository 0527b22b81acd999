"""Method registry: every sampler is a Python entry point in the group `grasp_bench.methods`.

Built-in methods register through the same group (in `pyproject.toml`) as a third-party package
does, so installing a package is all it takes to add a method. Entries are lazy: the sampler
class is imported only when a method is first used.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

from grasp_bench.bench.core.errors import DuplicateMethodError, UnknownMethodError, did_you_mean
from grasp_bench.bench.core.interface import GraspSampler

GROUP = "grasp_bench.methods"
ALL = "all"  # `--methods all`: every registered method, variants included

__all__ = [
    "GROUP", "ALL", "MethodEntry", "discover", "names", "get", "load_class", "find_checkpoint", "runnable",
]  # fmt: skip


@dataclass(frozen=True)
class MethodEntry:
    """One registered method: its name, the distribution that provides it, and its target."""

    name: str
    distribution: str
    target: str  # "module:attribute"

    def load(self) -> type[GraspSampler]:
        """Import the sampler class and check that it is one."""
        cls = metadata.EntryPoint(name=self.name, value=self.target, group=GROUP).load()
        if not (isinstance(cls, type) and issubclass(cls, GraspSampler)):
            raise TypeError(f"entry point {self.name!r} ({self.target}) is not a GraspSampler subclass")
        return cls


def discover() -> dict[str, MethodEntry]:
    """All registered methods by name, without importing them.

    Raises:
        DuplicateMethodError: if two distributions claim the same name.
    """
    found: dict[str, MethodEntry] = {}
    for dist in metadata.distributions():
        dist_name = dist.metadata["Name"] or "<unknown>"
        for ep in dist.entry_points:
            if ep.group != GROUP:
                continue
            entry = MethodEntry(ep.name, dist_name, ep.value)
            previous = found.get(ep.name)
            if previous is not None and previous != entry:
                # The same distribution seen twice on sys.path (e.g. an editable install next to
                # a stale one) with different targets is as ambiguous as two distributions.
                raise DuplicateMethodError(
                    f"method {ep.name!r} is registered twice: by {previous.distribution} "
                    f"({previous.target}) and by {entry.distribution} ({entry.target}); "
                    "uninstall one of them"
                )
            found[ep.name] = entry
    return dict(sorted(found.items()))


def names() -> list[str]:
    """Sorted names of all registered methods."""
    return list(discover())


def get(name: str) -> MethodEntry:
    """The entry for `name`, or an error listing the known names and the closest match."""
    entries = discover()
    if name in entries:
        return entries[name]
    known = ", ".join(entries) or "none"
    raise UnknownMethodError(f"unknown method {name!r}.{did_you_mean(name, entries)} Known methods: {known}")


def load_class(name: str) -> type[GraspSampler]:
    """Import and return the sampler class registered as `name`."""
    return get(name).load()


def find_checkpoint(cls: type[GraspSampler], directory: Path | None = None) -> Path | None:
    """The checkpoint file of a method in `directory` (default: the shipped checkpoints), if any."""
    if not cls.needs_checkpoint or cls.checkpoint_file is None:
        return None
    from grasp_bench.bench.core.paths import checkpoint_dir

    path = (directory or checkpoint_dir()) / cls.checkpoint_file
    return path if path.is_file() else None


def checkpoint_for(cls: type[GraspSampler], given: Path | None = None) -> Path | None:
    """The checkpoint a command loads `cls` from: `given` (a `--checkpoint` option) when set,
    else the shipped one (None for a method that needs none).

    Raises:
        GraspBenchError: `given` is not a file.
        CheckpointMissingError: the method needs a checkpoint and none is shipped.
    """
    from grasp_bench.bench.core.errors import CheckpointMissingError, GraspBenchError

    if given is not None:
        if not given.is_file():
            raise GraspBenchError(f"{given}: no such checkpoint file")
        return given
    found = find_checkpoint(cls)
    if cls.needs_checkpoint and found is None:
        raise CheckpointMissingError(f"method {cls.name!r} has no checkpoint ({cls.checkpoint_file}); train it "
                                     f"with `grasp-bench train {cls.name}` or pass --checkpoint")  # fmt: skip
    return found


def runnable(
    requested: tuple[str, ...] | list[str] | None, directory: Path | None = None
) -> tuple[list[tuple[MethodEntry, type[GraspSampler], Path | None]], list[str]]:
    """Methods that can run, with their checkpoints, and the names left out for lack of one.

    Args:
        requested: names asked for (each must be runnable); None for every registered method
            that is not a variant of another (`GraspSampler.variant_of`) and has its checkpoint
            or needs none; ("all",) for the same with the variants.
    Raises:
        CheckpointMissingError: a requested method has no checkpoint.
    """
    from grasp_bench.bench.core.errors import CheckpointMissingError

    explicit = bool(requested) and tuple(requested) != (ALL,)
    found, skipped = [], []
    for name in requested if explicit else names():
        entry = get(name)
        cls = entry.load()
        if not requested and cls.variant_of is not None:
            continue
        ckpt = find_checkpoint(cls, directory)
        if cls.needs_checkpoint and ckpt is None:
            if explicit:
                raise CheckpointMissingError(
                    f"method {name!r} has no checkpoint ({cls.checkpoint_file}); train it with "
                    f"`grasp-bench train {name}` or pass --checkpoints"
                )
            skipped.append(name)
            continue
        found.append((entry, cls, ckpt))
    return found, skipped
