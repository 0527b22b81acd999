"""ACRONYM loader and manifests, on the real Mug example in tests/fixtures/acronym."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from grasp_bench.bench.data import (
    DataFileError,
    build_acronym_manifest,
    load_manifest,
    manifest_hash,
    read_grasp_file,
    write_manifest,
)
from grasp_bench.bench.core.errors import GraspBenchError

ROOT = Path(__file__).resolve().parents[2] / "fixtures" / "acronym"
MUG = ROOT / "grasps" / "Mug_10f6e09036350e92b3f21f1137c3c347_0.0002682457830986903.h5"


def test_reads_the_real_mug() -> None:
    g = read_grasp_file(MUG, ROOT)
    assert g.transforms.shape == (2000, 4, 4)
    assert g.label_source == "flex"
    assert int(g.success.sum()) == 1290
    assert g.positives.shape == (1290, 4, 4) and g.negatives.shape == (710, 4, 4)
    assert g.category == "Mug"
    assert g.mass == pytest.approx(0.013088, rel=1e-3) and g.friction == 1.0
    mesh = g.mesh()
    assert np.allclose(np.sort(mesh.extents), [0.076, 0.101, 0.101], atol=2e-3)
    # Default mesh root is the parent of grasps/.
    assert read_grasp_file(MUG).mesh_file == g.mesh_file


def _copy(tmp_path: Path) -> Path:
    shutil.copytree(ROOT, tmp_path / "acr")
    return tmp_path / "acr" / "grasps" / MUG.name


@pytest.mark.parametrize("key", ["grasps/transforms", "object/file", "object/scale"])
def test_missing_key_names_file_and_key(tmp_path: Path, key: str) -> None:
    path = _copy(tmp_path)
    with h5py.File(path, "a") as f:
        del f[key]
    with pytest.raises(DataFileError, match=key) as info:
        read_grasp_file(path)
    assert str(path) in str(info.value) and isinstance(info.value, GraspBenchError)


def test_missing_label_and_pybullet_label(tmp_path: Path) -> None:
    path = _copy(tmp_path)
    with h5py.File(path, "a") as f:
        labels = f["grasps/qualities/flex/object_in_gripper"][()]
        del f["grasps/qualities/flex"]
    with pytest.raises(DataFileError, match="object_in_gripper"):
        read_grasp_file(path)
    with h5py.File(path, "a") as f:
        f["grasps/qualities/pybullet/object_in_gripper"] = labels
    g = read_grasp_file(path)
    assert g.label_source == "pybullet" and int(g.success.sum()) == 1290


def test_missing_mesh_and_truncated_file(tmp_path: Path) -> None:
    path = _copy(tmp_path)
    shutil.rmtree(tmp_path / "acr" / "meshes")
    with pytest.raises(DataFileError, match="object/file"):
        read_grasp_file(path)
    cut = tmp_path / "cut.h5"
    cut.write_bytes(MUG.read_bytes()[:50_000])
    with pytest.raises(DataFileError, match="cut.h5"):
        read_grasp_file(cut, ROOT)
    with pytest.raises(DataFileError, match="not found"):
        read_grasp_file(tmp_path / "nope.h5")


def _fake_acronym(tmp_path: Path, counts: dict[str, int]) -> Path:
    g = tmp_path / "acr" / "grasps"
    g.mkdir(parents=True)
    for cat, n in counts.items():
        for i in range(n):
            (g / f"{cat}_{i:04x}abc_0.01.h5").touch()
    return tmp_path / "acr"


def test_acronym_manifest_splits(tmp_path: Path) -> None:
    root = _fake_acronym(tmp_path, {"Mug": 20, "Bowl": 10, "Cup": 1, "Donut": 4, "Table": 3})
    m = build_acronym_manifest(root, seed=3)
    s = m.data["splits"]
    assert len(s["id"]) == 2 + 1 and len(s["train"]) == 18 + 9 + 1
    assert len(s["ood"]) == 4 and not any("Table" in f for v in s.values() for f in v)
    assert not set(s["id"]) & set(s["train"])
    assert build_acronym_manifest(root, seed=3).hash == m.hash
    assert build_acronym_manifest(root, seed=4).data["splits"]["id"] != s["id"]
    with pytest.raises(DataFileError, match="both ID and OOD"):
        build_acronym_manifest(root, ["Mug"], ["Mug"])


def test_manifest_roundtrip_and_hash(tmp_path: Path) -> None:
    data = {"splits": {"train": ["grasps/a.h5"]}, "name": "x"}
    m = write_manifest(tmp_path, data)
    assert load_manifest(tmp_path).hash == m.hash == manifest_hash(json.loads(json.dumps(data)))
    assert manifest_hash({"name": "x", "splits": {"train": ["grasps/a.h5"]}}) == m.hash
    with pytest.raises(DataFileError, match="manifest not found"):
        load_manifest(tmp_path / "missing")
    (tmp_path / "manifest.json").write_text("{")
    with pytest.raises(DataFileError, match="JSON"):
        load_manifest(tmp_path)


def _set_transforms(path: Path, transforms: np.ndarray) -> None:
    with h5py.File(path, "a") as f:
        del f["grasps/transforms"]
        f["grasps/transforms"] = transforms


def test_non_finite_or_non_rigid_ground_truth_is_refused_with_a_count(tmp_path: Path) -> None:
    """Such poses would give every method a perfect EMD of 0 (the solver's answer to NaN costs)."""
    path = _copy(tmp_path)
    transforms = read_grasp_file(path).transforms.copy()
    transforms[:100] = np.nan
    transforms[100:110, 0, 3] = np.inf
    transforms[110:115, :3, :3] *= 2.0  # a scaling, not a rotation
    transforms[115, 3] = (0.0, 0.0, 1.0, 1.0)  # a projective last row
    _set_transforms(path, transforms)
    with pytest.raises(DataFileError, match=r"116 of 2000 poses in 'grasps/transforms' are not finite rigid"):
        read_grasp_file(path)


def test_ground_truth_that_is_not_numbers_is_refused_in_one_line(tmp_path: Path) -> None:
    path = _copy(tmp_path)
    _set_transforms(path, np.full((3, 4, 4), b"1.0"))
    with pytest.raises(DataFileError, match=r"'grasps/transforms' holds \|S3 values, want numbers") as info:
        read_grasp_file(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize("text, message", [
    (b"[" * 100_000, "JSON nested too deeply"),
    (b'{"splits": "\xff\xfe"}', "not UTF-8 text"),
    (b'{"splits": {"id": "grasps/a.h5"}}', "split 'id' must be a list of grasp-file paths, got str"),
    (b'{"splits": {"id": [1, 2]}}', "split 'id' must be a list of grasp-file paths"),
    (b'{"splits": {"id": []}, "mesh_root": 3}', "key 'mesh_root' must be a string"),
    (b'{"splits": {"id": []}, "objects": {"a": 1}}', "each entry of 'objects'"),
])  # fmt: skip
def test_a_hostile_or_malformed_manifest_is_one_line_naming_it(tmp_path: Path, text: bytes, message: str) -> None:
    (tmp_path / "manifest.json").write_bytes(text)
    with pytest.raises(DataFileError, match=message) as info:
        load_manifest(tmp_path)
    assert str(tmp_path / "manifest.json") in str(info.value)
