"""The results store's file handling below its tables: the errors it raises, the check of a
file's first bytes, and a read-only connection that works on read-only media
(`bench.runner.store` re-exports the errors)."""

from __future__ import annotations

import sqlite3
from pathlib import Path

from grasp_bench.bench.core.errors import GraspBenchError

__all__ = ["StoreAccessError", "StoreBusyError", "StoreFormatError", "StoreUpgradeNeeded", "access_error",
           "check_header", "connect_readonly"]

_SQLITE_MAGIC = b"SQLite format 3\x00"


class StoreFormatError(GraspBenchError):
    """A file that is not a grasp-bench results store (or one of a newer format)."""


class StoreUpgradeNeeded(StoreFormatError):
    """A store of an older format (or from before the marker) opened read-only: it must be
    upgraded, which needs write access."""


class StoreAccessError(GraspBenchError):
    """A results store that cannot be read or written: read-only media, a full disk, I/O errors."""


class StoreBusyError(GraspBenchError):
    """Another sweep is writing to the same results store."""


def access_error(path: Path, exc: sqlite3.OperationalError) -> StoreAccessError:
    """One line for an SQLite failure that is about the medium, not the file's contents."""
    text, hint = str(exc), ""
    if "readonly" in text or "read-only" in text:
        text = "read-only media or file; a sweep must write its store: give a writable --out"
    elif "disk" in text:  # "database or disk is full", "disk I/O error" (also a file-size limit)
        hint = ("; the store keeps every job written before it (one transaction each): free space and "
                "rerun the same command to resume")
    return StoreAccessError(f"{path}: cannot use the results store ({text}){hint}")


def check_header(path: Path, readonly: bool = False) -> None:
    """Refuse a non-empty file that is not SQLite, by its first bytes (nothing is opened); when
    reading, refuse an empty file too (a store is never empty once made)."""
    if not path.exists():
        if readonly:
            raise StoreFormatError(f"{path}: no results store there")
        return
    if path.is_dir():
        raise StoreFormatError(f"{path}: is a folder, not a results store")
    if not path.is_file():
        raise StoreFormatError(f"{path}: is a special file (FIFO, socket or device), not a results store")
    try:
        with open(path, "rb") as f:
            head = f.read(len(_SQLITE_MAGIC))
    except OSError as exc:
        raise StoreAccessError(f"{path}: cannot read the results store ({exc.strerror or exc})") from None
    if head and head != _SQLITE_MAGIC:
        raise StoreFormatError(f"{path}: not a grasp-bench results store (not an SQLite file)")
    if readonly and not head:
        raise StoreFormatError(f"{path}: an empty file, not a grasp-bench results store (no sweep has "
                               "written it); refusing to read it")


def connect_readonly(path: Path) -> sqlite3.Connection:
    """A connection that does not write `path`'s tables, whatever media it is on.

    Tried in turn, each until a first read works: an ordinary connection with `query_only`
    (like a writer's, it tidies the WAL files away when it closes), then `mode=ro`, then
    `immutable=1`, which reads media where SQLite cannot make its shared-memory file (read-only
    media); the last is only tried when the others fail, since it would not see writes still
    in a WAL.
    """
    uri = Path(path).resolve().as_uri()
    targets = ((str(path), False), (f"{uri}?mode=ro", True), (f"{uri}?immutable=1", True))
    for i, (target, is_uri) in enumerate(targets):
        db = sqlite3.connect(target, uri=is_uri, timeout=60, isolation_level=None)
        try:
            db.execute("PRAGMA query_only=ON")
            db.execute("SELECT count(*) FROM sqlite_master").fetchone()
        except sqlite3.OperationalError as exc:
            db.close()
            if "locked" in str(exc) or i == len(targets) - 1:
                raise
            continue
        except BaseException:
            db.close()
            raise
        return db
    raise AssertionError("unreachable")
