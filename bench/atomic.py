"""Write a file or a folder so that readers only ever see the old or the complete new version.

Re-exports the package root's file primitives (`grasp_bench.atomic`) with the folder, space and
writability helpers; the rule they share: docs/store.md, "Writing files and folders".
"""

from __future__ import annotations

import contextlib
import errno
import filecmp
import os
import re
import shutil
import tempfile
from collections.abc import Iterator
from typing import IO
from pathlib import Path

from grasp_bench.atomic import atomic_path, check_out_dir, check_out_file, make_out_dir, temp_name
from grasp_bench.bench.errors import GraspBenchError

__all__ = ["atomic_dir", "atomic_path", "check_out_dir", "check_out_file", "check_writable",
           "copy_if_changed", "make_out_dir", "remove_stale_files", "reserve_space"]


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


_TEMP_FILE = re.compile(r".+\.(\d+)\.[0-9a-f]{8}\.tmp")  # `grasp_bench.atomic.temp_name`'s files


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
