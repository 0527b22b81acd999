"""`grasp-bench predict --cloud`: every unusable cloud is one line before any sampling and
nothing is written; a cloud of the wrong scale samples, with a one-line warning in metres."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import trimesh

from grasp_bench.bench import cli
from grasp_bench.bench.core.cloud_file import MAX_POINTS, read_cloud
from grasp_bench.bench.core.errors import GraspBenchError

_EMPTY_PLY = "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nend_header\n"


def _box(n: int = 256) -> np.ndarray:
    return trimesh.creation.box((0.06, 0.04, 0.10)).sample(n, seed=0).astype(np.float32)


def _predict(tmp_path: Path, cloud: Path) -> list[str]:
    return ["predict", "--method", "prior", "--cloud", str(cloud), "--out", str(tmp_path / "g.npy")]


def _write(path: Path, content: np.ndarray | str) -> Path:
    if isinstance(content, str):
        path.write_text(content)
    else:
        np.save(path, content)
    return path


@pytest.mark.parametrize(("name", "content", "message"), [
    ("one.npy", _box()[:1], "the cloud has 1 points; at least 32 are needed"),
    ("equal.npy", np.repeat(_box()[:1], 100, axis=0), "the cloud is degenerate: its 100 points all lie within 0 m"),
    ("nan.npy", np.where(np.arange(256)[:, None] == 3, np.nan, _box()), "1 of 256 points are not finite"),
    ("inf.npy", np.where(np.arange(256)[:, None] == 5, np.inf, _box()), "1 of 256 points are not finite"),
    ("pairs.npy", _box()[:, :2], "expected an (N, 3) array of points, got shape (256, 2)"),
    ("batch.npy", _box()[None], "expected an (N, 3) array of points, got shape (1, 256, 3)"),
    ("novertex.ply", _EMPTY_PLY, "unreadable as a point cloud (no points in the file)"),
])  # fmt: skip
def test_an_unusable_cloud_is_one_line_and_writes_nothing(tmp_path, capsys, name, content, message):
    cloud = _write(tmp_path / name, content)
    assert cli.main(_predict(tmp_path, cloud)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{cloud}: {message}" in err, err
    assert not (tmp_path / "g.npy").exists()


def test_a_cloud_of_more_than_max_points_is_refused_from_its_header(tmp_path, capsys):
    path = tmp_path / "huge.npy"
    np.lib.format.open_memmap(path, mode="w+", dtype=np.float32, shape=(MAX_POINTS + 1, 3)).flush()  # sparse
    started = time.monotonic()
    assert cli.main(_predict(tmp_path, path)) == 2
    assert time.monotonic() - started < 5  # the 120 MB of data are never read
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"the cloud has {MAX_POINTS + 1} points, more than the {MAX_POINTS}" in err


def test_the_point_bound_holds_for_text_clouds_too(tmp_path, monkeypatch):
    monkeypatch.setattr("grasp_bench.bench.core.cloud_file.MAX_POINTS", 100)
    path = tmp_path / "c.xyz"
    np.savetxt(path, _box(101))
    with pytest.raises(GraspBenchError, match="the cloud has 101 points, more than the 100"):
        read_cloud(path)


@pytest.mark.parametrize(("factor", "hint"), [
    (1000.0, "in millimetres? divide by 1000: 0.1 m)"),
    (0.001, "scaled down by mistake? multiply by 1000: 0.1 m)"),
])  # fmt: skip
def test_a_cloud_1000x_off_samples_with_a_one_line_warning_in_metres(tmp_path, capsys, factor, hint):
    cloud = _write(tmp_path / "c.npy", _box() * np.float32(factor))
    assert cli.main([*_predict(tmp_path, cloud), "--seed", "1"]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("grasp-bench: warning: the cloud spans ")
    assert "m along its longest axis; grasp-bench expects metres and an object of 0.005 m to 2 m" in err
    assert hint in err, err
    assert np.load(tmp_path / "g.npy").shape[1:] == (4, 4)
