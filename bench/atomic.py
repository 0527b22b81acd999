"""Write a file or a folder so that readers only ever see the old or the complete new version.

`atomic_path` (one file) is defined at the package root, `grasp_bench.atomic`, where `sim/`
uses it too; it is importable from here with the folder and writability helpers.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
import uuid
from collections.abc import Iterator
from pathlib import Path

from grasp_bench.atomic import atomic_path
from grasp_bench.bench.errors import GraspBenchError

__all__ = ["atomic_dir", "atomic_path", "check_writable"]


@contextlib.contextmanager
def atomic_dir(path: str | Path) -> Iterator[Path]:
    """Yield a temporary sibling folder to fill; it replaces the folder `path` only if the block succeeds.

    A writer that fails (a full disk, an exception, Ctrl-C) leaves the previous `path` as it
    was and removes its partial folder. The swap is two renames: a reader between them finds
    no `path` for that instant, never a half-written one.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    tmp.mkdir()
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.old")
    if path.exists():
        os.replace(path, old)
    os.replace(tmp, path)
    shutil.rmtree(old, ignore_errors=True)


def check_writable(path: str | Path) -> None:
    """Fail now, with one line, if a file cannot be written at `path` (before hours of work).

    Creates the missing parent folders and a probe file next to `path` (removed at once).

    Raises:
        GraspBenchError: `path` is a folder, or its folder cannot be made or written to.
    """
    path = Path(path)
    if path.is_dir():
        raise GraspBenchError(f"{path}: is a folder; give a file name")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path.parent, prefix=f".{path.name}.", suffix=".probe"):
            pass
    except OSError as exc:
        raise GraspBenchError(f"{path}: cannot write there ({exc.strerror or exc})") from exc
