"""Write a file so that readers only ever see the old or the complete new version.

The one file primitive every room needs, `sim/`'s decomposition cache included, so it lives at
the package root (standard library only); `grasp_bench.bench.atomic` adds atomic folders and the
writability probe on top of it. Every command that writes a file or a folder goes through here,
so they share one rule for an existing output path: a regular file (or, for a folder output, a
folder) is replaced; anything else (a device node, a FIFO, a socket, a symbolic-link loop) is
refused with one line and left as it was, never renamed over.
"""

from __future__ import annotations

import contextlib
import errno
import os
import stat
import uuid
from collections.abc import Iterator
from pathlib import Path

from grasp_bench.errors import GraspBenchError

__all__ = ["NAME_MAX", "atomic_path", "check_out_dir", "check_out_file", "make_out_dir", "temp_name"]



_KINDS = ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISSOCK, "a socket"))


def _kind(mode: int) -> str:
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


def _mode(path: Path) -> int | None:
    """The mode of what `path` names (links followed), None when nothing is there.

    Raises:
        GraspBenchError: a symbolic-link loop, or a path that cannot be looked at.
    """
    try:
        return os.stat(path).st_mode
    except FileNotFoundError:
        return None  # nothing there, or a dangling link (replaced like a file)
    except OSError as exc:
        what = "is a symbolic link loop" if exc.errno == errno.ELOOP else f"cannot write there ({exc.strerror})"
        raise GraspBenchError(f"{path}: {what}") from None


def check_out_file(path: str | Path) -> None:
    """Refuse an output file path that exists and is not a regular file.

    Raises:
        GraspBenchError: `path` is a folder, a device node, a FIFO, a socket or a link loop.
    """
    path = Path(path)
    mode = _mode(path)
    if mode is None or stat.S_ISREG(mode):
        return
    if stat.S_ISDIR(mode):
        raise GraspBenchError(f"{path}: is a folder; give a file name")
    raise GraspBenchError(f"{path}: is {_kind(mode)}, not a regular file; refusing to replace it "
                          "(give a file name)")


def check_out_dir(path: str | Path) -> None:
    """Refuse an output folder path that exists and is not a folder.

    Raises:
        GraspBenchError: `path` is a regular file, a device node, a FIFO, a socket or a link loop.
    """
    path = Path(path)
    mode = _mode(path)
    if mode is None or stat.S_ISDIR(mode):
        return
    what = "a file" if stat.S_ISREG(mode) else _kind(mode)
    raise GraspBenchError(f"{path}: is {what}, not a folder; give a folder name")


def make_out_dir(path: str | Path) -> Path:
    """`path` as an output folder: checked (`check_out_dir`) and made with its parents.

    Raises:
        GraspBenchError: `path` is not a folder, or cannot be made (read-only media, permissions).
    """
    path = Path(path)
    check_out_dir(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise GraspBenchError(f"{path}: cannot make the folder ({exc.strerror or exc})") from None
    return path


NAME_MAX = 255  # bytes in one file name on Linux's file systems (ext4, xfs, btrfs, tmpfs)


def temp_name(name: str, kind: str = "tmp") -> str:
    """A unique temporary sibling name for `name`: `name.<pid>.<8 hex>.<kind>`, with `name` cut
    (at a character boundary) where the whole would pass `NAME_MAX` bytes, so that a file whose
    own name is near the limit can still be written atomically."""
    tail = f".{os.getpid()}.{uuid.uuid4().hex[:8]}.{kind}"
    room = NAME_MAX - len(tail)
    encoded = os.fsencode(name)
    if len(encoded) > room:
        name = os.fsdecode(encoded[:room])  # a cut character stays bytes (surrogate escapes)
    return f"{name}{tail}"


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary sibling of `path` to write; it replaces `path` only if the block succeeds.

    An interrupted writer (an exception, or a kill before the rename) leaves `path` untouched.
    The temporary name is unique, so processes racing to write one path never share a file.

    Raises:
        GraspBenchError: `path` exists and is not a regular file (checked before and again just
            before the rename), or its folder cannot be made.
    """
    path = Path(path)
    check_out_file(path)
    make_out_dir(path.parent)
    tmp = path.with_name(temp_name(path.name))
    try:
        yield tmp
        check_out_file(path)  # something else may have been put there meanwhile
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    os.replace(tmp, path)
