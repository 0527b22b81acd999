"""Files that could run code are read as data only, and a store is safe to read while a sweep
writes it: the guarantees of docs/guarantees.md that no other test file holds."""

from __future__ import annotations

import pathlib
from pathlib import Path

import numpy as np
import pytest
import trimesh

from grasp_bench.bench import cli
from grasp_bench.bench.runner.store import JobSpec, ResultsStore, TrialRow


class _Payload:
    """Unpickling this runs `Path.touch(marker)`: proof that a loader unpickled it."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (pathlib.Path.touch, (self.marker,))


def _pickled_npy(path: Path, marker: Path) -> Path:
    np.save(path, np.array([_Payload(marker)] * 3, dtype=object), allow_pickle=True)
    np.load(path, allow_pickle=True)  # the test is not vacuous: unpickling runs it
    assert marker.exists()
    marker.unlink()
    return path


@pytest.mark.parametrize("command", ["evaluate", "predict"])
def test_a_pickled_npy_is_refused_in_one_line_and_never_runs(tmp_path, capsys, command):
    marker = tmp_path / "payload-ran"
    npy = _pickled_npy(tmp_path / "hostile.npy", marker)
    if command == "evaluate":
        mesh = tmp_path / "box.obj"
        trimesh.creation.box((0.04, 0.04, 0.04)).export(mesh)
        argv = ["evaluate", "--mesh", str(mesh), "--poses", str(npy), "--workers", "1"]
    else:
        argv = ["predict", "--method", "prior", "--cloud", str(npy), "--out", str(tmp_path / "g.npy")]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "hostile.npy" in err and "Traceback" not in err, err
    assert not marker.exists()


def _job(i: int) -> JobSpec:
    return JobSpec(key=f"k{i}", method="prior", T=1, split="id", object="Box", seed=i)


def test_a_reader_sees_only_committed_jobs_while_a_sweep_writes(tmp_path):
    """`report` while a sweep runs: SQLite's write-ahead log lets the reader go on, seeing each
    job whole or not at all, never waiting for the writer or blocking it."""
    path = tmp_path / "results.sqlite"
    trials = [TrialRow(grasp=0, success=True, reason="success", pose=np.eye(4))]
    with ResultsStore(path) as writer:
        run = writer.start_run({"T": [1]}, {}, {"prior": None}, {}, None)
        writer.write_job(run, _job(0), trials, {"latency_ms": 1.0, "nfe": 0, "emd": 0.1})
        with ResultsStore(path, readonly=True) as reader:
            with writer._transaction():  # a job half-written: inside its open transaction
                writer._db.execute("DELETE FROM trials WHERE job_key='k0'")
                writer._mark(run, _job(1), "done", None)
                assert reader.finished_keys() == {"k0"} and len(reader.frame("trials")) == 1
            writer.write_job(run, _job(2), trials, {"latency_ms": 1.0, "nfe": 0, "emd": 0.1})
            assert reader.finished_keys() == {"k0", "k1", "k2"}
