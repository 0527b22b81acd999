"""One writer per output: an advisory `flock` on a lock file beside it, held for a block.

The lock file is opened without following links and must be a regular file owned by the user
running grasp-bench: a planted symbolic link, folder, FIFO or device in its place is refused, so
taking the lock never truncates or writes anything but the lock file itself. The kernel
releases the lock when its holder ends, however it ends (kill -9 included), so a crashed run
never blocks a rerun.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import stat
from collections.abc import Callable, Iterator
from pathlib import Path

from grasp_bench.bench.core.errors import GraspBenchError

__all__ = ["LockFileError", "exclusive_lock"]

_FLAGS = os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC


class LockFileError(GraspBenchError):
    """The lock path holds something other than a lock file of this user, or cannot be made."""


def _refuse(lock_path: Path, what: str) -> LockFileError:
    return LockFileError(f"{lock_path}: {what}, not a lock file of yours; remove it or give another --out")


def _check(lock_path: Path, st: os.stat_result) -> None:
    if stat.S_ISLNK(st.st_mode):
        raise _refuse(lock_path, "is a symbolic link")
    if stat.S_ISDIR(st.st_mode):
        raise _refuse(lock_path, "is a folder")
    if not stat.S_ISREG(st.st_mode):
        raise _refuse(lock_path, "is a special file (FIFO, socket or device)")
    if st.st_uid != os.geteuid():
        raise _refuse(lock_path, f"is owned by another user (uid {st.st_uid})")


def _open(lock_path: Path) -> int:
    """The lock file's descriptor, refusing what `_check` refuses (before and after opening)."""
    with contextlib.suppress(FileNotFoundError):
        _check(lock_path, os.lstat(lock_path))  # never open a device or a FIFO at all
    try:
        lock_path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(lock_path, _FLAGS, 0o644)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise _refuse(lock_path, "is a symbolic link") from None
        if exc.errno == errno.EISDIR:
            raise _refuse(lock_path, "is a folder") from None
        if exc.errno == errno.EROFS:
            raise LockFileError(f"{lock_path.parent}: is on read-only media; cannot write there "
                                "(give a writable --out)") from None
        raise LockFileError(f"{lock_path}: cannot make the lock file ({exc.strerror or exc})") from None
    try:
        _check(lock_path, os.fstat(fd))  # what was opened, whatever was swapped in meanwhile
    except BaseException:
        os.close(fd)
        raise
    return fd


@contextlib.contextmanager
def exclusive_lock(lock_path: str | Path, busy: Callable[[str], GraspBenchError]) -> Iterator[None]:
    """Hold an exclusive `flock` on `lock_path` for the block, writing this process's pid into it.

    Args:
        busy: the error to raise when another process holds the lock, given the pid recorded
            in the file ("?" when none is); nothing is written then.
    Raises:
        LockFileError: the lock path is a link, a folder, a special file, another user's file,
            or cannot be made.
    """
    lock_path = Path(lock_path)
    fd = _open(lock_path)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
            raise busy(holder) from None
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        except OSError as exc:  # a full disk
            raise LockFileError(f"{lock_path}: cannot write the lock file ({exc.strerror or exc})") from None
        yield
    finally:
        os.close(fd)  # closing the descriptor releases the lock
