"""Shared fixtures: a throwaway third-party method package made on disk, a two-object test
dataset, and a tiny training dataset (two objects) built once per test session."""

from __future__ import annotations

import importlib
import json
import shutil
import sys
import textwrap
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import trimesh

ACRONYM_DATA = Path(__file__).parent / "fixtures" / "acronym"

FAKE_METHOD = '''
"""A third-party method: Euler steps of a tiny fixed "network" towards the cloud centroid."""
import numpy as np
from scipy.spatial.transform import Rotation
from grasp_bench.bench.core.interface import GraspSampler


class TowardsCentroid(GraspSampler):
    name = "{name}"
    description = "test plugin: drifts prior grasps towards the centroid"
    native_T = 4
    nfe_per_step = 1
    needs_checkpoint = False

    @classmethod
    def load(cls, checkpoint=None, device="cpu"):
        return cls()

    def encode(self, observation):
        return observation.cloud.mean(axis=0).astype(np.float64)

    def _velocity(self, p, centroid):
        return centroid - p

    def _sample(self, centroid, n, T, seed):
        rng = np.random.default_rng(seed)
        velocity = self.nfe.wrap(self._velocity)
        p = centroid + rng.standard_normal((n, 3))
        for _ in range(T):
            p = p + velocity(p, centroid) / T
        poses = np.tile(np.eye(4), (n, 1, 1))
        poses[:, :3, :3] = Rotation.random(n, random_state=rng).as_matrix()
        poses[:, :3, 3] = p
        return poses
'''


def make_plugin(root: Path, dist: str, module: str, method: str) -> Path:
    """Write an installed-looking distribution (module + .dist-info) registering `method`."""
    root.mkdir(parents=True, exist_ok=True)
    (root / f"{module}.py").write_text(FAKE_METHOD.format(name=method))
    info = root / f"{dist}-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(
        textwrap.dedent(
            f"""\
            [grasp_bench.methods]
            {method} = {module}:TowardsCentroid
            """
        )
    )
    return root


@pytest.fixture
def plugin_factory(monkeypatch):
    """`make(root, dist, module, method)`: write a plugin distribution and put it on sys.path."""

    def make(root: Path, dist: str, module: str, method: str) -> Path:
        make_plugin(root, dist, module, method)
        monkeypatch.syspath_prepend(str(root))
        importlib.invalidate_caches()
        return root

    return make


@pytest.fixture
def plugin_path(tmp_path, monkeypatch):
    """A directory on sys.path holding the distribution `gb-fake` with method `towards-centroid`."""
    root = make_plugin(tmp_path / "site", "gb_fake", "gb_fake_method", "towards-centroid")
    monkeypatch.syspath_prepend(str(root))
    importlib.invalidate_caches()
    yield root
    sys.modules.pop("gb_fake_method", None)


def _box_grasps() -> tuple[np.ndarray, np.ndarray]:
    """Grasps across the 4 cm side of a 6 x 4 x 10 cm box (positives) and far away (negatives)."""
    poses = np.tile(np.eye(4), (12, 1, 1))
    R = np.array([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    for i, z in enumerate(np.linspace(-0.03, 0.03, 12)):
        poses[i, :3, :3] = R
        poses[i, :3, 3] = (0.10 if i < 8 else 0.30, 0.0, z)
    return poses, np.arange(12) < 8


@pytest.fixture
def fake_load():
    """`make(others, cores=2)`: a `/proc/stat` reader (`LoadMonitor(read_stat=...)`) for a machine
    on which other processes use `others` cores besides this one."""

    def make(others: float, cores: int = 2):
        start = time.perf_counter()
        return lambda: (others * (time.perf_counter() - start) + time.process_time(), cores)

    return make


@pytest.fixture(scope="session")
def tiny_data(tmp_path_factory) -> Path:
    """Two objects: the real ACRONYM Mug (split id) and a 6 x 4 x 10 cm box (split ood)."""
    root = tmp_path_factory.mktemp("tiny")
    shutil.copytree(ACRONYM_DATA / "grasps", root / "grasps")
    shutil.copytree(ACRONYM_DATA / "meshes", root / "meshes")
    trimesh.creation.box((0.06, 0.04, 0.10)).export(root / "meshes" / "box.obj")
    poses, labels = _box_grasps()
    with h5py.File(root / "grasps" / "Box_test_1.0.h5", "w") as f:
        f["object/file"] = "meshes/box.obj"
        f["object/scale"] = 1.0
        f["object/mass"] = 0.05
        f["object/friction"] = 1.0
        f["grasps/transforms"] = poses
        f["grasps/qualities/pybullet/object_in_gripper"] = labels.astype(np.int64)
    mug = next(p.name for p in (root / "grasps").glob("Mug_*.h5"))
    manifest = {"format": "grasp-bench/manifest-v1", "name": "tiny", "mesh_root": ".",
                "splits": {"train": [], "id": [f"grasps/{mug}"], "ood": ["grasps/Box_test_1.0.h5"]}}
    (root / "manifest.json").write_text(json.dumps(manifest))
    np.save(root / "box_grasps.npy", poses)
    return root


@pytest.fixture(scope="session")
def train_data(tmp_path_factory) -> Path:
    """A two-object dataset (both in `train`) built by the real pipeline at tiny sizes."""
    from grasp_bench.bench.data.build import BuildConfig, ObjectSpec, build_dataset

    out = tmp_path_factory.mktemp("train_data")
    config = BuildConfig(seed=3, candidates=16, sdf_points=128, views=1, view_points=32)
    build_dataset(out, config, progress=False,
                  specs=[ObjectSpec("CellPhone", 0, "train"), ObjectSpec("Book", 0, "train")])
    return out
