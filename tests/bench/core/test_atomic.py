"""atomic_path: the target changes only when the writing block completes; outputs that are not
regular files (or folders) are refused; a killed writer's leftovers are cleaned."""

import errno
import os
import stat
import subprocess
import sys

import pytest

from grasp_bench.bench.core.atomic import atomic_dir, atomic_path, check_writable, make_out_dir, reserve_space
from grasp_bench.bench.core.errors import GraspBenchError


def test_replaces_the_file_on_success_and_keeps_it_on_failure(tmp_path):
    target = tmp_path / "sub" / "f.txt"
    with atomic_path(target) as tmp:
        tmp.write_text("new")
    assert target.read_text() == "new"
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("killed mid-write")
    assert target.read_text() == "new" and not tmp.exists()


def test_a_folder_is_replaced_whole_or_not_at_all(tmp_path):
    target = tmp_path / "report"
    with atomic_dir(target) as tmp:
        (tmp / "a.csv").write_text("1")
    with pytest.raises(OSError), atomic_dir(target) as tmp:
        (tmp / "a.csv").write_text("2")
        raise OSError(28, "No space left on device")
    assert [p.name for p in tmp_path.iterdir()] == ["report"] and (target / "a.csv").read_text() == "1"
    with atomic_dir(target) as tmp:
        (tmp / "b.csv").write_text("3")
    assert [p.name for p in target.iterdir()] == ["b.csv"]


def _special_files(tmp_path):
    """A FIFO, a symbolic-link loop and (where this user may make one) a character device."""
    fifo, loop = tmp_path / "fifo", tmp_path / "loop"
    os.mkfifo(fifo)
    loop.symlink_to(loop)
    found = {fifo: "FIFO", loop: "symbolic link loop"}
    try:
        os.mknod(tmp_path / "full", stat.S_IFCHR | 0o600, os.makedev(1, 7))  # what /dev/full is
        found[tmp_path / "full"] = "character device"
    except PermissionError:
        pass
    return found


def test_an_output_that_is_not_a_regular_file_is_refused_and_left_as_it_is(tmp_path):
    for path, kind in _special_files(tmp_path).items():
        before = os.lstat(path)
        with pytest.raises(GraspBenchError, match=f"{path.name}: is a {kind}"):
            with atomic_path(path) as tmp:
                tmp.write_text("new")
        after = os.lstat(path)
        assert (after.st_mode, after.st_ino) == (before.st_mode, before.st_ino)
        with pytest.raises(GraspBenchError, match=f"{path.name}: is a {kind}"):
            check_writable(path)
    assert not any(p.name.endswith(".tmp") for p in tmp_path.iterdir())


def test_an_output_folder_that_is_a_file_is_one_line(tmp_path):
    (tmp_path / "file").write_text("keep")
    for path in (tmp_path / "file", *_special_files(tmp_path)):
        with pytest.raises(GraspBenchError, match=f"{path.name}: is a"):
            make_out_dir(path)
        with pytest.raises(GraspBenchError, match=f"{path.name}: is a"):
            with atomic_dir(path):
                pass
    assert (tmp_path / "file").read_text() == "keep"


def test_a_killed_writers_temporary_folder_is_removed_by_the_next(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".report.{dead.pid}.0123abcd.tmp"  # what a kill -9'd report leaves
    stale.mkdir()
    (stale / "main_table.md").write_text("half")
    alive = tmp_path / f".report.{os.getpid()}.0123abcd.tmp"  # a report being written right now
    alive.mkdir()
    with atomic_dir(tmp_path / "report") as tmp:
        (tmp / "a.csv").write_text("1")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([alive.name, "report"])


def test_reserving_space_finds_a_full_disk_at_once(tmp_path, monkeypatch):
    def full(fd, offset, length):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "posix_fallocate", full)
    with pytest.raises(GraspBenchError, match=r"v.csv: cannot write there \(No space left on device\)"):
        with open(tmp_path / "v.csv", "w") as f:
            f.write("index,success\n")
            reserve_space(f, 1000, tmp_path / "v.csv")
