"""`kill -9` in the middle of `train`, `data build` and `data prepare`, then the same command
again: it resumes, nothing is corrupt, nothing is made twice, and no partial file is left.

Each command runs at tiny sizes in a subprocess that is killed outright once it has written
part of its output; the rerun (in this process) must finish it and match a run never killed.
`train` and `data build` run through their Python entry points with the CLI's settings shrunk
(`train` saves its state every 2 steps, `data build` makes 4 small objects), `data prepare`
through the command line itself.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch
import trimesh

from grasp_bench.bench import cli
from grasp_bench.bench.data import load_manifest, read_grasp_file
from grasp_bench.bench.data.build import BuildConfig, ObjectSpec, build_dataset
from grasp_bench.methods.common.checkpoint import load_torch_file, read_checkpoint
from grasp_bench.methods.common.trainer import state_path

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="kills with SIGKILL and reads /proc")

ENV = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "TQDM_DISABLE": "1"}


def _kill_when(argv: list[str], ready, timeout: float = 60, env: dict[str, str] = ENV) -> None:
    """Run `argv`, wait until `ready()` holds, then SIGKILL it (it must not have finished)."""
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + timeout
        while not ready():
            assert proc.poll() is None, f"it ended first: {proc.communicate()[1]}"
            assert time.monotonic() < deadline, "it never got there"
            time.sleep(0.02)
        proc.kill()
        proc.wait(timeout=30)
        assert proc.returncode == -9
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


def _planted_temp(folder: Path, name: str) -> Path:
    """A partial file such as a writer killed mid-write leaves (`NAME.<dead pid>.<hex>.tmp`)."""
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True, check=True).stdout.strip()  # fmt: skip
    path = folder / f"{name}.{dead}.0badf00d.tmp"
    path.write_bytes(b"half a file")
    return path


# -- train ------------------------------------------------------------------------------------

# The killed child trains each step at least STEP_DELAY seconds (a sleep before the loss, which
# changes no weight), so that on a fast machine the run cannot end between the state the test
# waits for and the kill; the runs in this process train at full speed.
STEP_DELAY = 0.1
_TRAIN_SCRIPT = """
import dataclasses, os, sys, time
from grasp_bench.bench import cli
from grasp_bench.methods.common import VNEncoderConfig
from grasp_bench.methods.graspmf import loss as _loss
from grasp_bench.methods.graspmf.sampler import GraspMFSampler

if os.environ.get("GRASP_BENCH_TEST_STEP_DELAY"):
    _call, _delay = _loss.GraspMFLoss.__call__, float(os.environ["GRASP_BENCH_TEST_STEP_DELAY"])
    _loss.GraspMFLoss.__call__ = lambda self, *args: time.sleep(_delay) or _call(self, *args)

GraspMFSampler.default_config = GraspMFSampler.default_config.with_changes(
    num_points=128, encoder=VNEncoderConfig(hidden_channels=8, out_channels=8, k=8, num_blocks=1),
    embed_dim=16, fourier_dim=8, trunk_dims=(32,), feature_dim=4, head_dims=(64,))
GraspMFSampler.train_config = dataclasses.replace(GraspMFSampler.train_config, cloud_points=128,
                                                  sdf_points=64, save_every=2)
sys.exit(cli.main(sys.argv[1:]))
"""


SLOW_ENV = {**ENV, "GRASP_BENCH_TEST_STEP_DELAY": str(STEP_DELAY)}


def _train_argv(data: Path, out: Path) -> list[str]:
    return ["train", "graspmf", "--data", str(data), "--out", str(out), "--steps", "24", "--objects-per-batch",
            "1", "--grasps-per-object", "4", "--threads", "1", "--validate-every", "0", "--no-progress"]  # fmt: skip


def _train_here(argv: list[str]) -> None:
    """The same shrunk `train` command, in this process."""
    namespace: dict[str, object] = {}
    exec(compile(_TRAIN_SCRIPT.replace("sys.exit(cli.main(sys.argv[1:]))", ""), "train", "exec"), namespace)
    assert cli.main(argv) == 0


def test_train_killed_with_sigkill_resumes_to_the_weights_of_a_run_never_killed(train_data, tmp_path, monkeypatch):
    from grasp_bench.methods.graspmf.sampler import GraspMFSampler

    for name in ("default_config", "train_config"):  # `_train_here` shrinks them; put them back after
        monkeypatch.setattr(GraspMFSampler, name, getattr(GraspMFSampler, name))
    out = tmp_path / "killed" / "graspmf.pt"
    state = state_path(out)
    _kill_when([sys.executable, "-c", _TRAIN_SCRIPT, *_train_argv(train_data, out)],
               lambda: state.is_file() and state.stat().st_size > 0 and time.sleep(0.5) is None, env=SLOW_ENV)
    assert not out.exists()  # killed before its checkpoint
    saved = load_torch_file(state, "training state")  # whole: written atomically
    assert 2 <= saved["step"] < 24
    stale = _planted_temp(state.parent, state.name)

    updates: list[int] = []
    adam_step = torch.optim.Adam.step
    monkeypatch.setattr(torch.optim.Adam, "step", lambda self, *a, **k: updates.append(1) or adam_step(self, *a, **k))
    _train_here(_train_argv(train_data, out))  # the lock died with the process: no "in use"
    assert len(updates) == 24 - saved["step"]  # resumed: the steps before the kill are not trained again
    _train_here(_train_argv(train_data, tmp_path / "straight" / "graspmf.pt"))
    resumed, straight = read_checkpoint(out), read_checkpoint(tmp_path / "straight" / "graspmf.pt")
    assert resumed.step == straight.step == 24
    assert all(np.array_equal(resumed.weights[k], straight.weights[k]) for k in straight.weights)
    assert not stale.exists() and not list(out.parent.glob("*.tmp"))



def _fresh_copy(dest: Path) -> Path:
    """The package's Python files that git tracks or would (what a fresh clone holds of the code) under
    `dest/grasp_bench`; returns the folder to put on PYTHONPATH."""
    root = Path(__file__).resolve().parents[3]
    tracked = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard", "*.py"], cwd=root,
                             capture_output=True, text=True, check=True)  # fmt: skip
    for rel in tracked.stdout.split():
        target = dest / "grasp_bench" / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes((root / rel).read_bytes())
    return dest


def test_a_state_carried_to_a_fresh_clone_resumes_to_the_weights_of_a_run_never_stopped(train_data, tmp_path,
                                                                                         monkeypatch):  # fmt: skip
    """A training whose machine goes away: its state file, copied beside the same --out in a fresh
    clone elsewhere, with the dataset at another path, finishes it bit for bit."""
    import shutil

    from grasp_bench.methods.graspmf.sampler import GraspMFSampler

    for name in ("default_config", "train_config"):
        monkeypatch.setattr(GraspMFSampler, name, getattr(GraspMFSampler, name))
    first = tmp_path / "machine-a" / "graspmf.pt"
    _kill_when([sys.executable, "-c", _TRAIN_SCRIPT, *_train_argv(train_data, first)],
               lambda: state_path(first).is_file() and time.sleep(0.5) is None, env=SLOW_ENV)
    clone = _fresh_copy(tmp_path / "machine-b" / "clone")
    data = tmp_path / "machine-b" / "data"
    shutil.copytree(train_data, data)
    moved = tmp_path / "machine-b" / "runs" / "graspmf.pt"
    moved.parent.mkdir(parents=True)
    shutil.copy(state_path(first), state_path(moved))
    env = {**ENV, "PYTHONPATH": str(clone)}
    done = subprocess.run([sys.executable, "-c", _TRAIN_SCRIPT, *_train_argv(data, moved)], env=env,
                          cwd=tmp_path / "machine-b", capture_output=True, text=True)  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    _train_here(_train_argv(train_data, tmp_path / "straight" / "graspmf.pt"))
    resumed, straight = read_checkpoint(moved), read_checkpoint(tmp_path / "straight" / "graspmf.pt")
    assert resumed.step == straight.step == 24
    assert all(np.array_equal(resumed.weights[k], straight.weights[k]) for k in straight.weights)


# -- data build -------------------------------------------------------------------------------

_BUILD = BuildConfig(seed=3, candidates=16, sdf_points=128, views=1, view_points=32)
_SPECS = [ObjectSpec("CellPhone", 0, "train"), ObjectSpec("Book", 0, "train"), ObjectSpec("Mug", 0, "id"),
          ObjectSpec("Bowl", 0, "train")]  # fmt: skip
def _build_in_subprocess(out: Path) -> list[str]:
    specs = ", ".join(f"ObjectSpec({s.category!r}, {s.index}, {s.split!r})" for s in _SPECS)
    script = ("import sys\nfrom grasp_bench.bench.data.build import BuildConfig, ObjectSpec, build_dataset\n"
              f"build_dataset(sys.argv[1], BuildConfig(seed=3, candidates=16, sdf_points=128, views=1, "
              f"view_points=32), progress=False, specs=[{specs}])\n")  # fmt: skip
    return [sys.executable, "-c", script, str(out)]


def _arrays(path: Path) -> dict[str, np.ndarray]:
    with h5py.File(path, "r") as f:
        out: dict[str, np.ndarray] = {}
        f.visititems(lambda name, item: out.__setitem__(name, item[()]) if isinstance(item, h5py.Dataset) else None)
    return out


def test_data_build_killed_with_sigkill_resumes_to_the_dataset_of_a_build_never_killed(tmp_path):
    out = tmp_path / "killed"
    _kill_when(_build_in_subprocess(out), lambda: len(list((out / "grasps").glob("*.h5"))) >= 1)
    made = sorted(p.name for p in (out / "grasps").glob("*.h5"))
    assert 1 <= len(made) < len(_SPECS) and not (out / "manifest.json").exists()
    stale = _planted_temp(out / "grasps", "Bowl_00_1.0.h5")

    resumed = build_dataset(out, _BUILD, progress=False, specs=_SPECS)
    straight = build_dataset(tmp_path / "straight", _BUILD, progress=False, specs=_SPECS)
    assert resumed.hash == straight.hash
    assert sorted(p.name for p in (out / "grasps").iterdir()) == sorted(f"{s.stem}.h5" for s in _SPECS)
    for spec in _SPECS:  # each object made once, whole, with the bytes of its arrays unchanged
        a, b = _arrays(out / "grasps" / f"{spec.stem}.h5"), _arrays(tmp_path / "straight" / "grasps" / f"{spec.stem}.h5")
        assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a), spec.stem
    assert not stale.exists()


# -- data prepare -----------------------------------------------------------------------------

def _box_file(root: Path, name: str) -> None:
    """`root/grasps/<name>.h5` and its mesh in ACRONYM's layout: a 6 x 4 x 10 cm box, six grasps."""
    category, mesh_id, scale = name.split("_")
    rel = f"meshes/{category}/{mesh_id}.obj"
    (root / rel).parent.mkdir(parents=True, exist_ok=True)
    box = trimesh.creation.box((0.06, 0.04, 0.10))
    box.apply_scale(1.0 / float(scale))
    box.export(root / rel)
    poses = np.tile(np.eye(4), (6, 1, 1))
    poses[:, 2, 3] = np.linspace(-0.03, 0.03, 6)
    (root / "grasps").mkdir(parents=True, exist_ok=True)
    with h5py.File(root / "grasps" / f"{name}.h5", "w") as f:
        f["object/file"], f["object/scale"] = rel, float(scale)
        f["grasps/transforms"] = poses
        f["grasps/qualities/flex/object_in_gripper"] = np.r_[np.ones(4), np.zeros(2)].astype(np.int64)


def test_data_prepare_killed_with_sigkill_resumes_and_prepares_each_object_once(tmp_path, capsys):
    src = tmp_path / "acr"
    names = [f"Box_b{i}_0.01" for i in range(8)]
    for name in names:
        _box_file(src, name)
    argv = ["data", "prepare", str(src), "--id-categories", "Box", "--ood-categories", "", "--val-meshes", "0",
            "--workers", "1", "--no-progress"]  # fmt: skip
    out = tmp_path / "killed"
    _kill_when([sys.executable, "-m", "grasp_bench.bench", *argv, "--out", str(out)],
               lambda: len(list((out / "grasps").glob("*.h5"))) >= 2)
    made = len(list((out / "grasps").glob("*.h5")))
    assert made < len(names) and not (out / "manifest.json").exists()
    for g in (out / "grasps").glob("*.h5"):
        read_grasp_file(g, out)  # whole: each renamed into place only when complete
    stale = _planted_temp(out / "grasps", f"{names[-1]}.h5")

    assert cli.main([*argv, "--out", str(out)]) == 0
    summary = capsys.readouterr().out
    assert f"{len(names) - made} prepared now, {made} already there" in summary
    assert cli.main([*argv, "--out", str(tmp_path / "straight")]) == 0
    capsys.readouterr()
    assert load_manifest(out).hash == load_manifest(tmp_path / "straight").hash
    assert sorted(p.name for p in (out / "grasps").iterdir()) == sorted(f"{n}.h5" for n in names)
    assert not stale.exists()


# -- no worker outlives its parent ------------------------------------------------------------

def _children(pid: int) -> list[int]:
    """The live processes whose parent is `pid`."""
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                fields = Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid and fields[0] != "Z":
                found.append(int(entry))
    return found


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _worker_argv(command: str, tmp_path: Path, tiny_data: Path) -> list[str]:
    """`command` at a size that keeps two workers busy for a minute."""
    if command == "data prepare":
        for i in range(40):
            _box_file(tmp_path / "acr", f"Box_w{i}_0.01")
        return ["-m", "grasp_bench.bench", "data", "prepare", str(tmp_path / "acr"), "--out", str(tmp_path / "out"),
                "--id-categories", "Box", "--ood-categories", "", "--workers", "2", "--no-progress"]  # fmt: skip
    if command == "data build":
        specs = ", ".join(f"ObjectSpec('Mug', {i}, 'train')" for i in range(20))
        return ["-c", "import sys\nfrom grasp_bench.bench.data.build import BuildConfig, ObjectSpec, build_dataset\n"
                f"build_dataset(sys.argv[1], BuildConfig(), workers=2, progress=False, specs=[{specs}])\n",
                str(tmp_path / "out")]  # fmt: skip
    grasps = np.load(tiny_data / "box_grasps.npy")  # simulated, not refused by the pre-check
    np.save(tmp_path / "many.npy", np.repeat(grasps, 200, axis=0))
    return ["-m", "grasp_bench.bench", "evaluate", "--mesh", str(tiny_data / "meshes" / "box.obj"), "--poses",
            str(tmp_path / "many.npy"),
            "--workers", "2"]  # fmt: skip


@pytest.mark.parametrize("command", ["evaluate", "data build", "data prepare"])
def test_the_workers_exit_when_their_parent_is_killed_with_sigkill(command, tmp_path, tiny_data):
    proc = subprocess.Popen([sys.executable, *_worker_argv(command, tmp_path, tiny_data)], env=ENV,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    try:
        deadline = time.monotonic() + 60
        while len(workers := _children(proc.pid)) < 2:
            assert proc.poll() is None and time.monotonic() < deadline, "the workers never started"
            time.sleep(0.05)
        time.sleep(0.5)
        proc.kill()
        proc.wait(timeout=30)
        deadline = time.monotonic() + 10
        while any(_alive(p) for p in workers) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not [p for p in workers if _alive(p)]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
