"""`grasp-bench predict`: a user's cloud in, grasps in the cloud's frame out, one-line errors."""

import os
import stat

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from grasp_bench.bench import cli
from grasp_bench.bench.core.cloud_file import MIN_POINTS, read_cloud, units_warning
from grasp_bench.bench.core.errors import GraspBenchError


def _box_cloud(n: int = 600, seed: int = 0) -> np.ndarray:
    """Points on a 4 x 6 x 10 cm box surface, centred at the origin (metres)."""
    box = trimesh.creation.box(extents=(0.04, 0.06, 0.10))
    points, _ = trimesh.sample.sample_surface(box, n, seed=seed)
    return np.asarray(points, np.float32)


@pytest.mark.parametrize("suffix", [".npy", ".xyz", ".ply"])
def test_read_cloud_reads_each_format(tmp_path, suffix):
    cloud = _box_cloud()
    path = tmp_path / f"c{suffix}"
    if suffix == ".npy":
        np.save(path, np.hstack([cloud, np.ones((len(cloud), 3))]))  # extra columns are ignored
    elif suffix == ".xyz":
        np.savetxt(path, cloud, header="x y z")
    else:
        trimesh.PointCloud(cloud).export(path)
    read = read_cloud(path)
    assert read.shape == cloud.shape and read.dtype == np.float32
    np.testing.assert_allclose(read, cloud, atol=1e-6)


@pytest.mark.parametrize(("name", "content", "message"), [
    ("empty.npy", np.zeros((0, 3)), "empty"),
    ("flat.npy", np.zeros((100, 2)), "shape (100, 2)"),
    ("vector.npy", np.zeros(300), "shape (300,)"),
    ("few.npy", np.zeros((MIN_POINTS - 1, 3)), f"at least {MIN_POINTS}"),
    ("nan.npy", np.vstack([np.zeros((99, 3)), [[np.nan, 0, 0]]]), "1 of 100 points are not finite"),
    ("text.npy", np.array([["a", "b", "c"]] * 40), "dtype"),
    ("far.npy", _box_cloud().astype(np.float64) * 1e29, "(metres expected): a cloud must lie within 10000 m"),
    ("point.npy", np.ones((100, 3)), "the cloud is degenerate: its 100 points all lie within 0 m"),
    ("junk.ply", b"not a ply file", "unreadable"),
    ("junk.xyz", b"1 2 three\n", "unreadable"),
    ("cloud.pcd", b"", "unsupported cloud format '.pcd'"),
])  # fmt: skip
def test_bad_clouds_are_one_line_errors(tmp_path, name, content, message):
    path = tmp_path / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        np.save(path, content)
    with pytest.raises(GraspBenchError, match=message.replace("(", r"\(").replace(")", r"\)")):
        read_cloud(path)
    with pytest.raises(GraspBenchError, match="no such file"):
        read_cloud(tmp_path / "absent.npy")


def test_units_warning_flags_millimetres_only():
    cloud = _box_cloud()
    assert units_warning(cloud) is None
    assert "millimetres" in units_warning(1000 * cloud)


@pytest.mark.parametrize("method", ["graspmf", "prior"])
def test_predict_returns_grasps_in_the_clouds_frame(tmp_path, capsys, method):
    """The cloud is moved 1 m away and rotated: the grasps must come back around it, not around
    the origin (grasp centres 10 cm along the approach, within reach of the cloud)."""
    R = Rotation.from_euler("xyz", [40, -70, 120], degrees=True).as_matrix()
    offset = np.array([0.6, -0.4, 0.8])
    cloud = _box_cloud() @ R.T + offset
    np.save(tmp_path / "cloud.npy", cloud)
    out, rrd = tmp_path / "g.npy", tmp_path / "g.rrd"
    args = ["predict", "--method", method, "--cloud", str(tmp_path / "cloud.npy"), "--grasps", "16", "--T", "1",
            "--out", str(out), "--rrd", str(rrd), "--device", "auto"]  # fmt: skip
    assert cli.main(args) == 0
    printed = capsys.readouterr().out
    assert f"{method}: 16 grasps at T=1" in printed and "on cpu" in printed
    poses = np.load(out)
    assert poses.shape == (16, 4, 4) and np.isfinite(poses).all()
    rotations = poses[:, :3, :3]
    np.testing.assert_allclose(rotations @ rotations.transpose(0, 2, 1), np.broadcast_to(np.eye(3), (16, 3, 3)),
                               atol=1e-5)  # fmt: skip
    np.testing.assert_allclose(np.linalg.det(rotations), 1.0, atol=1e-5)
    centres = poses[:, :3, 3] + 0.10 * poses[:, :3, 2]
    # Within 0.5 m of the cloud (the prior's spread is 0.125 m per axis); the origin is 1.1 m away.
    assert np.median(np.linalg.norm(centres - offset, axis=1)) < 0.3
    assert rrd.stat().st_size > 0


def test_predict_refuses_the_oracle_and_bad_options(tmp_path, capsys):
    np.save(tmp_path / "c.npy", _box_cloud())
    base = ["predict", "--cloud", str(tmp_path / "c.npy")]
    assert cli.main([*base, "--method", "oracle"]) == 2
    assert cli.main([*base, "--method", "prior", "--grasps", "0"]) == 2
    assert cli.main([*base, "--method", "prior", "--out", str(tmp_path / "g.txt")]) == 2
    assert cli.main([*base, "--method", "prior", "--device", "tpu"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 4 and all(line.startswith("grasp-bench: error:") for line in err)


def test_predict_writes_nothing_for_a_degenerate_cloud(tmp_path, capsys):
    np.save(tmp_path / "c.npy", np.full((100, 3), 0.25))
    out = tmp_path / "g.npy"
    assert cli.main(["predict", "--method", "prior", "--cloud", str(tmp_path / "c.npy"), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "degenerate" in err and not out.exists()


def test_predict_refuses_more_grasps_than_fit_when_parsing(tmp_path, capsys, monkeypatch):
    def never(name):  # what took the memory: sampling 10 million grasps in one batch
        raise AssertionError("a sampler was loaded")

    monkeypatch.setattr("grasp_bench.bench.core.registry.load_class", never)
    np.save(tmp_path / "c.npy", _box_cloud())
    with pytest.raises(SystemExit) as info:
        cli.main(["predict", "--method", "prior", "--cloud", str(tmp_path / "c.npy"), "--grasps", "10000000"])
    err = capsys.readouterr().err
    assert info.value.code == 2 and "argument --grasps: at most 10000" in err and "10000000" in err


def test_predict_refuses_an_out_that_is_not_a_regular_file_before_sampling(tmp_path, capsys):
    np.save(tmp_path / "c.npy", _box_cloud())
    os.mkfifo(tmp_path / "g.npy")
    assert cli.main(["predict", "--method", "prior", "--cloud", str(tmp_path / "c.npy"),
                     "--out", str(tmp_path / "g.npy")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "g.npy: is a FIFO (named pipe), not a regular file" in err
    assert stat.S_ISFIFO(os.lstat(tmp_path / "g.npy").st_mode)
