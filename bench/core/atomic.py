"""Write a file or a folder so that readers only ever see the old or the complete new version.

The one file primitive every room needs, `sim/`'s decomposition cache included, so it lives in
the harness's lowest floor, `bench/core/` (standard library only), with the atomic folders and
the space and writability helpers. Every command that writes a file or a folder goes through
here, so they share one rule for an existing output path: a regular file (or, for a folder
output, a folder) is replaced; anything else (a device node, a FIFO, a socket, a symbolic-link
loop) is refused with one line and left as it was, never renamed over (docs/store.md, "Writing
files and folders").
"""

from __future__ import annotations

import contextlib
import errno
import filecmp
import os
import re
import shutil
import stat
import tempfile
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import IO

from grasp_bench.bench.core.errors import GraspBenchError

__all__ = ["NAME_MAX", "atomic_dir", "atomic_path", "check_out_dir", "check_out_file",
           "check_writable", "copy_if_changed", "make_out_dir", "remove_stale_files",
           "reserve_space", "temp_name"]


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



def _remove_stale(path: Path) -> None:
    """Remove the temporary and old folders that a killed writer of `path` left beside it (those
    whose writer process is gone)."""
    pattern = re.compile(rf"\.{re.escape(path.name)}\.(\d+)\.[0-9a-f]{{8}}\.(tmp|old)")
    for sibling in path.parent.iterdir():
        match = pattern.fullmatch(sibling.name)
        if match is None or not sibling.is_dir() or sibling.is_symlink():
            continue
        try:
            os.kill(int(match.group(1)), 0)
        except ProcessLookupError:
            shutil.rmtree(sibling, ignore_errors=True)
        except (OSError, OverflowError):
            continue  # alive (another user's), or no such pid: leave it


_TEMP_FILE = re.compile(r".+\.(\d+)\.[0-9a-f]{8}\.tmp")  # `temp_name`'s files


def remove_stale_files(folder: str | Path, recursive: bool = False) -> int:
    """Remove the temporary files (`atomic_path`'s `NAME.<pid>.<8 hex>.tmp`) that writers killed
    outright (`kill -9`, a power cut) left in `folder` (and its subfolders with `recursive`);
    a file whose writer is still running, or another user's, is left alone. The number removed.

    Called once per run by the commands that resume into a folder (`data build`, `data prepare`,
    `train`), so a killed run leaves no partial file behind once it is rerun.
    """
    folder = Path(folder)
    if not folder.is_dir():
        return 0
    removed = 0
    for path in folder.rglob("*.tmp") if recursive else folder.glob("*.tmp"):
        match = _TEMP_FILE.fullmatch(path.name)
        if match is None or path.is_symlink() or not path.is_file():
            continue
        try:
            os.kill(int(match.group(1)), 0)
        except ProcessLookupError:
            path.unlink(missing_ok=True)
            removed += 1
        except (OSError, OverflowError):
            continue  # alive (another user's), or no such pid: leave it
    return removed


@contextlib.contextmanager
def atomic_dir(path: str | Path) -> Iterator[Path]:
    """Yield a temporary sibling folder to fill; it replaces the folder `path` only if the block succeeds.

    A writer that fails (a full disk, an exception, Ctrl-C) leaves the previous `path` as it
    was and removes its partial folder; the partial folders of writers killed outright
    (`kill -9`) are removed by the next writer. The swap is two renames: a reader between them
    finds no `path` for that instant, never a half-written one.
    """
    path = Path(path)
    make_out_dir(path.parent)
    check_out_dir(path)
    _remove_stale(path)
    tmp = path.with_name(temp_name(f".{path.name}"))
    tmp.mkdir()
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = path.with_name(temp_name(f".{path.name}", "old"))
    if path.exists():
        os.replace(path, old)
    os.replace(tmp, path)
    shutil.rmtree(old, ignore_errors=True)


def check_writable(path: str | Path) -> None:
    """Fail now, with one line, if a file cannot be written at `path` (before hours of work).

    Creates the missing parent folders and a probe file next to `path` (removed at once).

    Raises:
        GraspBenchError: `path` is a folder or another file that is not a regular one, or its
            folder cannot be made or written to.
    """
    path = Path(path)
    check_out_file(path)
    make_out_dir(path.parent)
    try:
        with tempfile.NamedTemporaryFile(dir=path.parent, prefix=f".{path.name}.", suffix=".probe"):
            pass
    except OSError as exc:
        raise GraspBenchError(f"{path}: cannot write there ({exc.strerror or exc})") from exc


def reserve_space(f: IO, nbytes: int, path: str | Path) -> None:
    """Flush what was written to the open file `f` to disk and reserve `nbytes` for it, so that a
    full disk is found before the work whose results the file will hold, not after. The file
    then has `nbytes` bytes (zeros past what was written): truncate it when done.

    Raises:
        GraspBenchError: the disk has no room (or the file cannot be written).
    """
    try:
        f.flush()
        os.fsync(f.fileno())
        try:
            os.posix_fallocate(f.fileno(), 0, max(1, nbytes))
        except OSError as exc:
            if exc.errno not in (errno.EOPNOTSUPP, errno.EINVAL):  # no reservation there: the write above is the check
                raise
    except OSError as exc:
        raise GraspBenchError(f"{path}: cannot write there ({exc.strerror or exc})") from None


def copy_if_changed(src: str | Path, dst: str | Path) -> None:
    """Copy `src` to `dst` byte for byte (through `atomic_path`) unless `dst` already holds the
    same bytes; processes racing to copy one file each write their own temporary file."""
    src, dst = Path(src), Path(dst)
    if dst.is_file() and filecmp.cmp(src, dst, shallow=False):
        return
    with atomic_path(dst) as tmp:
        shutil.copyfile(src, tmp)
