"""A two-object embedded build through the real simulator, then the torch dataset and CLI."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from grasp_bench.bench.cli import main
from grasp_bench.bench.data import load_manifest, read_grasp_file
from grasp_bench.bench.data.build import BuildConfig, ObjectSpec, build_dataset
from grasp_bench.bench.data.torch_dataset import GraspDataset, make_loader

CONFIG = BuildConfig(seed=7, candidates=16, sdf_points=256, views=2, view_points=64)
SPECS = [ObjectSpec("CellPhone", 0, "train"), ObjectSpec("Pencil", 0, "ood")]


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("embedded")
    build_dataset(out, CONFIG, progress=False, specs=SPECS)
    return out


def test_build_writes_acronym_format(built: Path) -> None:
    m = load_manifest(built)
    assert m.data["splits"]["train"] == ["grasps/CellPhone_00_1.0.h5"]
    assert m.data["splits"]["ood"] == ["grasps/Pencil_00_1.0.h5"]
    g = read_grasp_file(built / "grasps" / "CellPhone_00_1.0.h5")
    assert g.label_source == "pybullet" and g.category == "CellPhone"
    assert 0 < len(g.success) <= 16 and g.success.any()
    assert m.data["objects"]["grasps/CellPhone_00_1.0.h5"]["n_positive"] == int(g.success.sum())
    assert g.extras["cloud/points"].shape == (1024, 3)
    assert g.extras["sdf/points"].shape == (256, 3) and g.extras["sdf/values"].shape == (256,)
    assert g.extras["views/points"].shape == (2, 64, 3)
    assert g.extras["views/observed"].shape == (2, len(g.success))
    assert g.mesh().is_watertight


def test_build_is_deterministic_and_resumes(built: Path, tmp_path: Path) -> None:
    h5 = built / "grasps" / "Pencil_00_1.0.h5"
    stamp = h5.stat().st_mtime_ns
    again = build_dataset(built, CONFIG, progress=False, specs=SPECS)
    assert h5.stat().st_mtime_ns == stamp  # skipped, not rebuilt
    fresh = build_dataset(tmp_path, CONFIG, progress=False, specs=SPECS[1:])
    a, b = read_grasp_file(h5), read_grasp_file(tmp_path / "grasps" / h5.name)
    assert np.array_equal(a.transforms, b.transforms) and np.array_equal(a.success, b.success)
    assert np.array_equal(a.extras["sdf/values"], b.extras["sdf/values"])
    assert again.data["objects"][f"grasps/{h5.name}"] == fresh.data["objects"][f"grasps/{h5.name}"]


def test_objects_built_in_parallel_are_the_same_files(built: Path, tmp_path: Path) -> None:
    parallel = build_dataset(tmp_path, CONFIG, workers=2, progress=False, specs=SPECS)
    assert parallel.hash == load_manifest(built).hash
    for spec in SPECS:
        a, b = (read_grasp_file(root / "grasps" / f"{spec.stem}.h5") for root in (built, tmp_path))
        assert np.array_equal(a.transforms, b.transforms) and np.array_equal(a.success, b.success)
        for key in ("cloud/points", "sdf/values", "views/points", "views/observed"):
            assert np.array_equal(a.extras[key], b.extras[key]), key


def test_torch_dataset_recentres_and_rotates(built: Path) -> None:
    ds = GraspDataset(built, "train", n_grasps=5, n_points=256, n_sdf=100, seed=1)
    item = ds[0]
    assert item["cloud"].shape == (256, 3) and item["grasps"].shape == (5, 4, 4)
    assert item["sdf_points"].shape == (100, 3) and item["sdf_values"].shape == (100,)
    assert item["cloud"].mean(0).abs().max() < 1e-5
    R, c = item["rotation"].double(), item["centroid"].double()
    back = torch.eye(4, dtype=torch.float64)
    back[:3, :3], back[:3, 3] = R.T, c
    g = read_grasp_file(built / "grasps" / "CellPhone_00_1.0.h5")
    pos = torch.as_tensor(g.positives)
    restored = back @ item["grasps"].double()
    dist = (restored[:, None] - pos[None]).abs().amax(dim=(-1, -2)).amin(dim=1)
    assert dist.max() < 1e-5  # each item grasp is a stored positive, moved rigidly
    assert torch.equal(ds[0]["grasps"], item["grasps"])
    ds.set_epoch(1)
    assert not torch.equal(ds[0]["rotation"], item["rotation"])
    batch = next(iter(make_loader(ds, batch_size=2)))
    assert batch["cloud"].shape == (1, 256, 3) and batch["object_id"] == ["CellPhone_00_1.0"]
    partial = GraspDataset(built, "ood", n_grasps=3, n_points=64, observation="partial")[0]
    assert partial["cloud"].shape == (64, 3)


def test_cli_info_and_show(built: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["data", "info", "--data", str(built)]) == 0
    text = capsys.readouterr().out
    assert "[train] 1 objects" in text and "Pencil_00_1.0" in text
    assert main(["data", "show", "Pencil_00_1.0", "--data", str(built), "--out", str(tmp_path)]) == 0
    assert (tmp_path / "Pencil_00_1.0.png").stat().st_size > 10_000
    assert (tmp_path / "Pencil_00_1.0.rrd").stat().st_size > 1_000
    assert main(["data", "show", "Nope", "--data", str(built)]) == 2
    assert "no object 'Nope'" in capsys.readouterr().err


def test_resuming_with_other_settings_is_refused(built: Path) -> None:
    from grasp_bench.bench.core.errors import GraspBenchError

    other = BuildConfig(seed=8, candidates=16, sdf_points=256, views=2, view_points=64)
    with pytest.raises(GraspBenchError, match="seed"):
        build_dataset(built, other, progress=False, specs=SPECS)
