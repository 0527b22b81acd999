"""Processes and signals: SIGTERM, SIGKILL of the parent, Ctrl-C in `evaluate`, a dead worker.

Each test starts the real command in a subprocess on the tiny dataset's box (fast trials) and
checks the exit status, the message, that no child process outlives the command, and that the
store takes a rerun.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from grasp_bench.bench.runner.executors import LocalExecutor
from grasp_bench.bench.runner.store import ResultsStore
from grasp_bench.bench.runner.plan import SweepConfig
from grasp_bench.bench.runner.sweep import run_sweep

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")

ENV = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "TQDM_DISABLE": "1"}


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.fixture
def start():
    """`start(argv, **popen_kwargs)`: the command in a subprocess, killed if the test fails.

    SIGINT is reset to its default in the child: a test run from a background shell job
    inherits SIGINT ignored, and Python then installs no Ctrl-C handler.
    """
    procs: list[subprocess.Popen] = []

    def run(argv: list[str], **kwargs) -> subprocess.Popen:
        kwargs.setdefault("stdout", subprocess.PIPE)
        kwargs.setdefault("stderr", subprocess.PIPE)
        procs.append(subprocess.Popen(argv, env=ENV, text=True,
                                      preexec_fn=_default_sigint,  # noqa: PLW1509 - no threads yet
                                      **kwargs))
        return procs[-1]

    yield run
    for proc in procs:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


def _children(pid: int) -> list[int]:
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                found.append(int(entry))
    return found


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _wait_for_workers(proc: subprocess.Popen, n: int = 2, timeout: float = 60) -> list[int]:
    """The command's child processes, once `n` of them are spawned workers."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        children = _children(proc.pid)
        workers = [c for c in children if "multiprocessing-fork" in _cmdline(c)]
        if len(workers) >= n:
            return children
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    raise AssertionError("the workers never started")


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_text().replace("\0", " ")
    except OSError:
        return ""


def _assert_all_gone(pids: list[int], timeout: float = 10) -> None:
    deadline = time.monotonic() + timeout
    while any(_alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not [p for p in pids if _alive(p)], [_cmdline(p) for p in pids if _alive(p)]


def _sweep_argv(tiny_data: Path, out: Path) -> list[str]:
    return [sys.executable, "-m", "grasp_bench.bench", "sweep", "--methods", "oracle",
            "--split", "ood", "--seeds", "0,1", "--grasps", "12", "--workers", "2",
            "--data", str(tiny_data), "--out", str(out), "--latency-repeats", "1", "--no-progress"]


def test_sigterm_stops_a_sweep_like_ctrl_c_and_the_rerun_resumes(tiny_data, tmp_path, start):
    proc = start(_sweep_argv(tiny_data, tmp_path / "run"))
    children = _wait_for_workers(proc)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 128 + signal.SIGTERM
    assert "interrupted (SIGTERM)" in err and "rerun the same command to resume" in err
    _assert_all_gone(children)
    config = SweepConfig(out=tmp_path / "run", methods=("oracle",), splits=("ood",), seeds=(0, 1),
                         grasps=12, workers=2, data=tiny_data, latency_repeats=1)
    rerun = run_sweep(config, progress=False)  # the same sweep as the command's
    assert rerun.planned == 2 and rerun.skipped + rerun.done == 2 and rerun.failed == []


def test_workers_end_when_the_sweep_is_killed_with_sigkill(tiny_data, tmp_path, start):
    proc = start(_sweep_argv(tiny_data, tmp_path / "run"), stdout=subprocess.DEVNULL,
                 stderr=subprocess.DEVNULL)
    children = _wait_for_workers(proc)
    proc.kill()
    proc.wait()
    _assert_all_gone(children)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])  # HUP: exit status 129
def test_evaluate_stops_at_once_and_leaves_no_process(tmp_path, tiny_data, signum, start):
    grasps = np.load(tiny_data / "box_grasps.npy")
    np.save(tmp_path / "many.npy", np.repeat(grasps, 200, axis=0))  # 2400 trials: minutes of work
    argv = [sys.executable, "-m", "grasp_bench.bench", "evaluate", "--mesh",
            str(tiny_data / "meshes" / "box.obj"), "--poses", str(tmp_path / "many.npy"),
            "--workers", "2"]
    proc = start(argv)
    children = _wait_for_workers(proc)
    time.sleep(1.0)
    start = time.monotonic()
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    assert time.monotonic() - start < 10
    assert proc.returncode == 128 + signum and f"interrupted ({signal.Signals(signum).name})" in err
    assert "Traceback" not in err
    _assert_all_gone(children)


def test_a_killed_worker_fails_only_its_job_and_the_sweep_goes_on(tiny_data, tmp_path, monkeypatch):
    """The Mug job's chunk is running when its worker is killed: that job alone fails."""
    executors: list[LocalExecutor] = []

    def make_executor(backend, workers, address):
        executors.append(LocalExecutor(workers))
        return executors[-1]

    monkeypatch.setattr("grasp_bench.bench.runner.sweep.make_executor", make_executor)
    killed = []

    def kill_the_mug_worker(job):
        if killed:
            return
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            for worker in list(executors[0]._pool._pool):
                task = worker.task
                if task is not None and "Mug" in str(task.args[0]["name"]):
                    os.kill(worker.process.pid, signal.SIGKILL)
                    killed.append(worker.process.pid)
                    return
            time.sleep(0.01)

    config = SweepConfig(out=tmp_path / "run", methods=("oracle",), splits=("ood", "id"), seeds=(0,),
                         grasps=6, workers=2, data=tiny_data, latency_warmup=1, latency_repeats=1)
    result = run_sweep(config, progress=False, on_job=kill_the_mug_worker)
    assert killed
    assert [(j.split, j.object[:3]) for j, _ in result.failed] == [("id", "Mug")]
    assert "killed by signal 9" in result.failed[0][1] and result.done == 1
    with ResultsStore(config.out / "results.sqlite") as store:
        jobs = store.frame("jobs")
    assert sorted(jobs.status) == ["done", "failed"]
    again = run_sweep(config, progress=False)
    assert (again.skipped, again.done, again.failed) == (1, 1, [])


def test_data_info_into_a_closed_pipe_ends_quietly(start):
    proc = start([sys.executable, "-m", "grasp_bench.bench", "data", "info"])
    proc.stdout.close()  # like `| head` that has read enough, before the first line is written
    err = proc.stderr.read()
    assert proc.wait(timeout=60) == 128 + signal.SIGPIPE
    assert "Traceback" not in err and "BrokenPipeError" not in err and err == ""
