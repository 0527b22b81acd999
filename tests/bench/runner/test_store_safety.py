"""The results store against other files, concurrent creators and a second sweep."""

import errno
import hashlib
import os
import re
import sqlite3
import subprocess
import sys
import textwrap
import time

import numpy as np
import pandas as pd
import pytest

from grasp_bench.bench import cli
from grasp_bench.bench.runner.store import (
    _SCHEMA,
    APPLICATION_ID,
    FORMAT_VERSION,
    JobSpec,
    ResultsStore,
    StoreBusyError,
    StoreFormatError,
    TrialRow,
    one_sweep_at_a_time,
)


def _digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _old_schema(version):
    """The tables as a grasp-bench of store format `version` (1, 2 or 3) created them."""
    schema = re.sub(r",\n    oversample INTEGER, survivors INTEGER[^\n]*(?=\n\))", "", _SCHEMA)  # format 4
    assert "oversample" not in schema
    if version == 3:
        return schema
    schema = re.sub(r"\n    view INTEGER,(?=\n)", "", schema)  # trials: before its PRIMARY KEY
    schema = re.sub(r",\n    view INTEGER[^\n]*(?=\n\))", "", schema)  # the other tables: last
    assert "view" not in schema
    if version == 1:
        schema = schema.replace(",\n    other_load REAL, latency_busy INTEGER", "")
        assert "other_load" not in schema
    return schema


def test_a_foreign_sqlite_file_is_refused_and_left_untouched(tmp_path):
    path = tmp_path / "results.sqlite"
    with sqlite3.connect(path) as db:
        db.execute("CREATE TABLE invoices (id INTEGER, total REAL)")
        db.execute("INSERT INTO invoices VALUES (1, 9.5)")
    db.close()
    before = _digest(path)
    with pytest.raises(StoreFormatError, match="not a grasp-bench results store.*invoices"):
        ResultsStore(path)
    assert _digest(path) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.sqlite"]


def test_a_file_that_is_not_sqlite_is_refused(tmp_path, capsys):
    (tmp_path / "results.sqlite").write_text("method,T\noracle,1\n")
    assert cli.main(["report", "--run", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not a grasp-bench results store (not an SQLite file)" in err


def test_a_store_written_before_the_format_marker_is_recognised_and_stamped(tmp_path):
    path = tmp_path / "results.sqlite"
    with sqlite3.connect(path) as db:
        db.executescript(_old_schema(1))
        db.execute("INSERT INTO jobs VALUES ('k', 1, 'prior', 1, 'id', 'o', 0, 'done', NULL, 0)")
    db.close()
    with ResultsStore(path) as store:
        assert store.finished_keys() == {"k"}
    with sqlite3.connect(path) as db:
        assert db.execute("PRAGMA application_id").fetchone()[0] == APPLICATION_ID
        assert db.execute("PRAGMA user_version").fetchone()[0] == FORMAT_VERSION


def test_a_store_of_a_newer_format_is_refused(tmp_path):
    path = tmp_path / "results.sqlite"
    ResultsStore(path).close()
    with sqlite3.connect(path) as db:
        db.execute(f"PRAGMA user_version = {FORMAT_VERSION + 1}")
    db.close()
    with pytest.raises(StoreFormatError, match="newer"):
        ResultsStore(path)


def test_processes_creating_stores_at_once_all_succeed(tmp_path):
    """Several processes create the same new stores at the same moments ("database is locked")."""
    script = textwrap.dedent("""
        import sys, time
        from pathlib import Path
        from grasp_bench.bench.runner.store import ResultsStore
        root, start = Path(sys.argv[1]), float(sys.argv[2])
        for k in range(12):
            while time.time() < start + 0.25 * k:
                time.sleep(0.0005)
            store = ResultsStore(root / f"{k}.sqlite")
            store.start_run({}, {}, {}, {}, None)
            store.close()
    """)
    start = time.time() + 6  # after every process has imported
    procs = [subprocess.Popen([sys.executable, "-c", script, str(tmp_path), str(start)],
                              stderr=subprocess.PIPE, text=True) for _ in range(6)]
    errors = [p.communicate(timeout=120)[1] for p in procs]
    assert [p.returncode for p in procs] == [0] * 6, [e.strip().splitlines()[-1:] for e in errors]
    with ResultsStore(tmp_path / "0.sqlite") as store:
        assert len(store.frame("runs")) == 6


def test_a_second_sweep_on_a_busy_store_stops_before_doing_anything(tmp_path, tiny_data, capsys):
    store = tmp_path / "run" / "results.sqlite"
    with one_sweep_at_a_time(store):
        with pytest.raises(StoreBusyError), one_sweep_at_a_time(store):
            pass
        code = cli.main(["sweep", "--methods", "oracle", "--split", "ood", "--grasps", "4",
                         "--data", str(tiny_data), "--out", str(tmp_path / "run"), "--no-progress"])
        err = capsys.readouterr().err
    assert code == 2 and "in use by another sweep (pid" in err and "another --out" in err
    assert not store.exists()
    with one_sweep_at_a_time(store):  # released by its holder
        pass


def test_a_format_1_store_is_upgraded_in_place_and_keeps_its_rows(tmp_path):
    path = tmp_path / "results.sqlite"
    with sqlite3.connect(path) as db:
        db.executescript(_old_schema(1))
        db.execute("INSERT INTO samples VALUES ('old', 'prior', 1, 'id', 'o', 0, 2.5, 0.1, 0, 0.9, 0.4, 1)")
        db.execute(f"PRAGMA application_id = {APPLICATION_ID}")
        db.execute("PRAGMA user_version = 1")
    db.close()
    with ResultsStore(path) as store:
        old = store.frame("samples").set_index("job_key").loc["old"]
        assert old.latency_ms == 2.5 and old.torch_threads == 1 and old.isna()[["other_load", "latency_busy"]].all()
        run = store.start_run({}, {}, {}, {}, None)
        job = JobSpec("prior", 1, "id", "o2", 0, "new")
        store.write_job(run, job, [TrialRow(0, True, "success", np.eye(4))],
                        {"latency_ms": 1.0, "torch_threads": 1, "other_load": 1.8, "latency_busy": True})
        store.set_latency("old", {"latency_ms": 3.0, "latency_iqr_ms": 0.2, "torch_threads": 1,
                                  "other_load": 0.1, "latency_busy": False})
        samples = store.frame("samples").set_index("job_key")
    assert samples.loc["new", "latency_busy"] == 1 and samples.loc["new", "other_load"] == 1.8
    assert samples.loc["old", "latency_busy"] == 0 and samples.loc["old", "latency_ms"] == 3.0
    with sqlite3.connect(path) as db:
        assert db.execute("PRAGMA user_version").fetchone()[0] == FORMAT_VERSION == 4


def test_a_format_2_store_gains_the_view_column_and_its_jobs_stay_full_cloud_jobs(tmp_path):
    path = tmp_path / "results.sqlite"
    with sqlite3.connect(path) as db:
        db.executescript(_old_schema(2))
        db.execute("INSERT INTO planned VALUES ('old', 1, 'prior', 1, 'id', 'o', 0)")
        db.execute("INSERT INTO jobs VALUES ('old', 1, 'prior', 1, 'id', 'o', 0, 'done', NULL, 0)")
        db.execute("INSERT INTO trials VALUES ('old', 'prior', 1, 'id', 'o', 0, 0, 1, 'success', ?)",
                   (np.eye(4).tobytes(),))
        db.execute(f"PRAGMA application_id = {APPLICATION_ID}")
        db.execute("PRAGMA user_version = 2")
    db.close()
    with ResultsStore(path) as store:
        run = store.start_run({}, {}, {}, {}, None)
        job = JobSpec("prior", 1, "id", "o", 0, "new", view=2)
        store.record_plan(run, [job])
        store.write_job(run, job, [TrialRow(0, False, "collision_at_start", np.eye(4))], {})
        frames = {t: store.frame(t).set_index("job_key") for t in ("planned", "jobs", "trials", "samples")}
    for table in ("planned", "jobs", "trials"):
        assert pd.isna(frames[table].loc["old", "view"]), table
        assert frames[table].loc["new", "view"] == 2, table
    assert frames["samples"].loc["new", "view"] == 2


def test_a_format_3_store_gains_the_filter_columns_and_its_jobs_stay_unfiltered(tmp_path):
    path = tmp_path / "results.sqlite"
    with sqlite3.connect(path) as db:
        db.executescript(_old_schema(3))
        db.execute("INSERT INTO samples VALUES ('old', 'prior', 1, 'id', 'o', 0, 2.5, 0.1, 0, 0.9, 0.4, 1, 0.2, 0, NULL)")
        db.execute(f"PRAGMA application_id = {APPLICATION_ID}")
        db.execute("PRAGMA user_version = 3")
    db.close()
    with ResultsStore(path) as store:
        run = store.start_run({}, {}, {}, {}, None)
        job = JobSpec("prior+cloud", 1, "id", "o", 0, "new", filter="cloud")
        store.write_job(run, job, [TrialRow(0, False, "filtered_out", np.full((4, 4), np.nan))],
                        {"nfe": 0, "oversample": 4, "survivors": 0})
        samples = store.frame("samples").set_index("job_key")
    assert samples.loc["old", "latency_ms"] == 2.5 and samples.loc[["old"], ["oversample", "survivors"]].isna().all(axis=None)
    assert samples.loc["new", "oversample"] == 4 and samples.loc["new", "survivors"] == 0
    assert job.sampler == "prior"
    with sqlite3.connect(path) as db:
        assert db.execute("PRAGMA user_version").fetchone()[0] == FORMAT_VERSION
    db.close()


def _small_store(run_dir):
    """A store holding one finished oracle job (closed: no WAL files left beside it)."""
    job = JobSpec("oracle", 1, "id", "a", 0, "k")
    with ResultsStore(run_dir / "results.sqlite") as store:
        run = store.start_run({"grasps": 2, "seeds": [0], "native_T": {"oracle": 1}}, {}, {}, {}, None)
        store.record_plan(run, [job])
        store.write_job(run, job, [TrialRow(g, True, "success", np.eye(4)) for g in range(2)],
                        {"latency_ms": 1.0, "nfe": 0, "emd": 0.5})
    return run_dir / "results.sqlite"


def _on_read_only_media(folder, argv):
    """Run `grasp-bench ARGV` with `folder` read-only: unwritable by this user, or for root (whom
    permissions do not stop) a read-only bind mount in a mount namespace of its own."""
    command = [sys.executable, "-m", "grasp_bench.bench", *argv]
    if os.geteuid() != 0:
        for path in (folder / "results.sqlite", folder):
            path.chmod(0o555)
        return subprocess.run(command, capture_output=True, text=True, timeout=300)
    script = 'mount --bind "$0" "$0" && mount -o remount,ro,bind "$0" "$0" || exit 99; exec "$@"'
    try:
        proc = subprocess.run(["unshare", "--mount", "sh", "-c", script, str(folder), *command],
                              capture_output=True, text=True, timeout=300)
    except FileNotFoundError:
        pytest.skip("no unshare to make a read-only mount")
    if proc.returncode == 99 or "unshare failed" in proc.stderr:
        pytest.skip(f"cannot make a read-only mount here ({proc.stderr.strip()})")
    return proc


def test_a_store_on_read_only_media_is_reported_and_a_sweep_there_says_so(tmp_path):
    store = _small_store(tmp_path / "ro")
    before = _digest(store)
    proc = _on_read_only_media(tmp_path / "ro", ["report", "--run", str(tmp_path / "ro"), "--out",
                                                 str(tmp_path / "elsewhere"), "--no-recording"])
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "elsewhere" / "main_table.csv").is_file() and _digest(store) == before
    proc = _on_read_only_media(tmp_path / "ro", ["sweep", "--methods", "prior", "--split", "id", "--objects", "1",
                                                 "--grasps", "2", "--T", "1", "--out", str(tmp_path / "ro")])
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert re.search(r"ro: is on read-only media; cannot write there|lock: cannot make the lock file \(Permission",
                     proc.stderr)  # the latter for a user without root, who gets a read-only folder
    assert sorted(p.name for p in (tmp_path / "ro").iterdir()) == ["results.sqlite"]
    (tmp_path / "ro").chmod(0o755)


def test_a_store_opened_for_reading_cannot_be_written(tmp_path):
    store = _small_store(tmp_path)
    with ResultsStore(store, readonly=True) as reader:
        assert reader.finished_keys() == {"k"}
        with pytest.raises(sqlite3.OperationalError, match="readonly|query_only|read-only"):
            reader._db.execute("DELETE FROM jobs")
    with ResultsStore(store) as store:
        assert store.finished_keys() == {"k"}


def test_report_does_not_turn_an_empty_file_into_a_store(tmp_path, capsys):
    (tmp_path / "results.sqlite").touch()
    assert cli.main(["report", "--run", str(tmp_path), "--no-recording"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "an empty file, not a grasp-bench results store" in err
    assert (tmp_path / "results.sqlite").stat().st_size == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.sqlite"]


def test_a_disk_error_at_sweep_start_is_not_called_a_foreign_file(tmp_path, tiny_data, capsys, monkeypatch):
    connect = sqlite3.connect

    class FailingDisk(sqlite3.Connection):
        def execute(self, *args, **kwargs):
            raise sqlite3.OperationalError("disk I/O error")

    monkeypatch.setattr(sqlite3, "connect", lambda *a, **k: connect(*a, **{**k, "factory": FailingDisk}))
    code = cli.main(["sweep", "--methods", "oracle", "--split", "ood", "--grasps", "4", "--data", str(tiny_data),
                     "--out", str(tmp_path / "run"), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert "results.sqlite: cannot use the results store (disk I/O error)" in err
    assert "not a grasp-bench results store" not in err


def test_a_sweep_on_read_only_media_says_so_in_one_line(tmp_path, tiny_data, capsys, monkeypatch):
    real_open = os.open

    def read_only_media(path, flags, *args, **kwargs):  # what a read-only mount answers a writer
        if str(path).startswith(str(tmp_path / "run")) and flags & (os.O_WRONLY | os.O_RDWR | os.O_CREAT):
            raise OSError(errno.EROFS, "Read-only file system", str(path))
        return real_open(path, flags, *args, **kwargs)

    (tmp_path / "run").mkdir()
    monkeypatch.setattr(os, "open", read_only_media)
    code = cli.main(["sweep", "--methods", "oracle", "--split", "ood", "--grasps", "4", "--data", str(tiny_data),
                     "--out", str(tmp_path / "run"), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "run: is on read-only media; cannot write there" in err, err


@pytest.mark.parametrize("plant", ["symlink", "folder", "fifo", "other user"])
def test_a_planted_lock_file_is_refused_and_nothing_is_written_through_it(tmp_path, tiny_data, capsys, plant):
    run = tmp_path / "run"
    run.mkdir()
    lock, target = run / "results.sqlite.lock", tmp_path / "precious.txt"
    target.write_text("keep me\n")
    if plant == "symlink":
        lock.symlink_to(target)
    elif plant == "folder":
        lock.mkdir()
    elif plant == "fifo":
        os.mkfifo(lock)
    else:
        if os.geteuid() != 0:
            pytest.skip("making another user's file needs root")
        lock.touch()
        os.chown(lock, 4321, -1)
    code = cli.main(["sweep", "--methods", "oracle", "--split", "ood", "--grasps", "4", "--data", str(tiny_data),
                     "--out", str(run), "--no-progress"])
    err = capsys.readouterr().err
    why = {"symlink": "is a symbolic link", "folder": "is a folder", "fifo": "is a special file",
           "other user": "is owned by another user"}[plant]
    assert code == 2 and err.count("\n") == 1 and f"results.sqlite.lock: {why}" in err, err
    assert target.read_text() == "keep me\n" and not (run / "results.sqlite").exists()
