"""Inputs refused before any simulation: grasp dtypes, meshes beyond pybullet, unwritable --out."""

import errno
import os
import stat

import numpy as np
import pytest
import trimesh

from grasp_bench import sim
from grasp_bench.bench.cli import main
from grasp_bench.sim import InvalidGraspsError, InvalidMeshError, Reason, SimObject, evaluate_grasps

from .conftest import box, centred_grasp

AWAY = centred_grasp((0.15, 0.0, 0.0))  # nothing between the fingers: decided by the pre-check


@pytest.mark.parametrize("dtype", [np.float32, np.float64, np.int64])
def test_float32_float64_and_integer_grasps_are_accepted(dtype):
    far = np.eye(4)
    far[:3, 3] = (1, 0, 0)  # a metre away, exact in every dtype
    grasps = np.stack([far, far]).astype(dtype)
    reasons = [v.reason for v in evaluate_grasps(box(0.04), grasps, workers=1)]
    assert reasons == [Reason.NOTHING_BETWEEN_FINGERS] * 2


@pytest.mark.parametrize(("grasps", "message"), [
    (np.stack([AWAY] * 20).astype(np.float16), "float16 are too coarse"),
    (np.stack([AWAY] * 2).astype(np.complex128), "dtype complex128"),
    (np.stack([AWAY] * 2).astype(str), "dtype <U"),
    (np.stack([AWAY] * 2).astype(bool), "dtype bool"),
    (np.stack([AWAY] * 2).astype(object), "dtype object"),
])
def test_other_grasp_dtypes_are_refused(grasps, message):
    with pytest.raises(InvalidGraspsError, match=message):
        evaluate_grasps(box(0.04), grasps, workers=1)


def test_a_mesh_beyond_pybullets_limits_is_refused_before_any_worker(monkeypatch):
    small = box(0.04)
    sphere = trimesh.creation.icosphere(subdivisions=7, radius=0.05)  # 163842 vertices
    huge = SimObject("sphere.obj", np.asarray(sphere.vertices), np.asarray(sphere.faces, np.int64),
                     small.mass, small.friction, small.com, small.inertia)
    monkeypatch.setattr("grasp_bench.sim.evaluate.WorkerPool", None)  # never reached
    with pytest.raises(InvalidMeshError, match=r"sphere.obj: 163842 vertices .* exceed pybullet's limit"):
        evaluate_grasps(huge, np.stack([centred_grasp()] * 4), workers=2)


def test_evaluate_checks_out_before_simulating(tmp_path, capsys, monkeypatch):
    mesh_path, grasps_path = tmp_path / "box.obj", tmp_path / "grasps.npy"
    trimesh.creation.box((0.04, 0.04, 0.04)).export(mesh_path)
    np.save(grasps_path, np.stack([centred_grasp()]))
    (tmp_path / "a_file").write_text("")

    def never(*args, **kwargs):
        raise AssertionError("simulated before checking --out")

    monkeypatch.setattr(sim, "evaluate_grasps", never)
    code = main(["evaluate", "--mesh", str(mesh_path), "--poses", str(grasps_path), "--workers", "1",
                 "--out", str(tmp_path / "a_file" / "v.csv")])
    err = capsys.readouterr().err
    assert code == 2 and "v.csv: cannot write there" in err and err.count("\n") == 1


def test_float16_grasps_from_the_command_line_are_one_line(tmp_path, capsys):
    mesh_path, grasps_path = tmp_path / "box.obj", tmp_path / "grasps.npy"
    trimesh.creation.box((0.04, 0.04, 0.04)).export(mesh_path)
    np.save(grasps_path, np.stack([centred_grasp()] * 3).astype(np.float16))
    assert main(["evaluate", "--mesh", str(mesh_path), "--poses", str(grasps_path), "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert "float16" in err and err.count("\n") == 1


def test_big_endian_float64_grasps_are_accepted():
    far = np.eye(4)
    far[:3, 3] = (1, 0, 0)
    grasps = np.stack([far, far]).astype(">f8")  # as numpy saves them on a big-endian machine
    reasons = [v.reason for v in evaluate_grasps(box(0.04), grasps, workers=1)]
    assert reasons == [Reason.NOTHING_BETWEEN_FINGERS] * 2


def _evaluate_argv(tmp_path, out):
    mesh_path, grasps_path = tmp_path / "box.obj", tmp_path / "grasps.npy"
    trimesh.creation.box((0.04, 0.04, 0.04)).export(mesh_path)
    np.save(grasps_path, np.stack([centred_grasp()]))
    return ["evaluate", "--mesh", str(mesh_path), "--poses", str(grasps_path), "--workers", "1", "--out", str(out)]


def _never(*args, **kwargs):
    raise AssertionError("simulated before checking --out")


def test_evaluate_refuses_an_out_that_is_not_a_regular_file(tmp_path, capsys, monkeypatch):
    os.mkfifo(tmp_path / "v.csv")
    monkeypatch.setattr(sim, "evaluate_grasps", _never)
    assert main(_evaluate_argv(tmp_path, tmp_path / "v.csv")) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "v.csv: is a FIFO (named pipe), not a regular file" in err
    assert stat.S_ISFIFO(os.lstat(tmp_path / "v.csv").st_mode)


def test_evaluate_finds_a_full_disk_before_simulating(tmp_path, capsys, monkeypatch):
    def full(fd, offset, length):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "posix_fallocate", full)
    monkeypatch.setattr(sim, "evaluate_grasps", _never)
    assert main(_evaluate_argv(tmp_path, tmp_path / "v.csv")) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "v.csv: cannot write" in err and "No space left on device" in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["box.obj", "grasps.npy"]


def test_evaluate_writes_exactly_its_rows_after_reserving_room(tmp_path, capsys):
    assert main(_evaluate_argv(tmp_path, tmp_path / "v.csv")) == 0
    rows = (tmp_path / "v.csv").read_bytes()
    assert b"\0" not in rows and rows.decode().splitlines()[0] == "index,success,reason"
    assert len(rows.decode().splitlines()) == 2
