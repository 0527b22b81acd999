"""Write a file so that readers only ever see the old or the complete new version.

The one file primitive every room needs, `sim/`'s decomposition cache included, so it lives at
the package root (standard library only); `grasp_bench.bench.atomic` adds atomic folders and the
writability probe on top of it.
"""

from __future__ import annotations

import contextlib
import os
import uuid
from collections.abc import Iterator
from pathlib import Path

__all__ = ["atomic_path"]


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary sibling of `path` to write; it replaces `path` only if the block succeeds.

    An interrupted writer (an exception, or a kill before the rename) leaves `path` untouched.
    The temporary name is unique, so processes racing to write one path never share a file.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        yield tmp
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    os.replace(tmp, path)
