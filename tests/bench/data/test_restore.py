"""The large set restored from its labels pack is the full build, file for file; a damaged pack
or an interrupted restore never leaves a half-written set."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.data import load_manifest
from grasp_bench.bench.data.build import BuildConfig, ObjectSpec, build_dataset
from grasp_bench.bench.data.restore import REPORT_NAME, array_digests, check_labels_file, pack_labels, restore_large_set

CONFIG = BuildConfig(seed=5, candidates=12, sdf_points=128, views=2, view_points=48, wide_instances=1)
SPECS = [ObjectSpec("Bottle", 0, "train", wide=True), ObjectSpec("Book", 0, "train", wide=True),
         ObjectSpec("Mug", 4, "id")]  # fmt: skip


@pytest.fixture(scope="module")
def full_build(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, str]:
    """A tiny large-set build, its labels pack and the pack's sha256."""
    root = tmp_path_factory.mktemp("restore")
    build_dataset(root / "full", CONFIG, progress=False, specs=SPECS)
    sha = pack_labels(root / "full", root / "labels.h5", progress=False)
    return root / "full", root / "labels.h5", sha


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_a_restore_is_the_full_build(full_build: tuple[Path, Path, str], tmp_path: Path) -> None:
    full, pack, sha = full_build
    restored = restore_large_set(tmp_path, progress=False, pack=pack, expected_sha256=sha)
    assert restored.hash == load_manifest(full).hash
    built, made = _files(full), _files(tmp_path)
    report = json.loads(made.pop(REPORT_NAME))
    assert report == {"objects": 2, "identical": 2, "drawn_otherwise": {}}
    assert sorted(built) == sorted(made)
    for rel in built:  # h5 files, meshes, manifest.json, build.json: byte for byte
        assert made[rel] == built[rel], rel


def test_the_pack_keeps_only_what_cannot_be_drawn_again(full_build: tuple[Path, Path, str]) -> None:
    full, pack, _ = full_build
    h5_bytes = sum(p.stat().st_size for p in (full / "grasps").glob("*_w*.h5"))
    assert pack.stat().st_size < 0.6 * h5_bytes  # clouds, SDF samples and view points stay out


def test_a_damaged_pack_is_refused_before_anything_is_written(full_build: tuple[Path, Path, str],
                                                              tmp_path: Path) -> None:  # fmt: skip
    _, pack, sha = full_build
    damaged = tmp_path / "labels.h5"
    data = bytearray(pack.read_bytes())
    data[len(data) // 2] ^= 0xFF
    damaged.write_bytes(bytes(data))
    out = tmp_path / "large"
    with pytest.raises(GraspBenchError, match="damaged"):
        restore_large_set(out, progress=False, pack=damaged, expected_sha256=sha)
    assert not out.exists()
    with pytest.raises(GraspBenchError, match="no labels pack"):
        check_labels_file(tmp_path / "missing.h5", None)


def test_an_interrupted_restore_resumes_and_redoes_only_what_is_missing_or_wrong(
        full_build: tuple[Path, Path, str], tmp_path: Path) -> None:  # fmt: skip
    full, pack, sha = full_build
    restore_large_set(tmp_path, progress=False, pack=pack, expected_sha256=sha)
    (tmp_path / "manifest.json").unlink()  # killed before the manifest: no usable set
    (tmp_path / "grasps" / "Book_w000_1.0.h5").unlink()
    bottle = tmp_path / "grasps" / "Bottle_w000_1.0.h5"
    kept_stamp = (tmp_path / "grasps" / "Mug_04_1.0.h5").stat().st_mtime_ns
    bottle.write_bytes(b"not an h5 file")
    again = restore_large_set(tmp_path, progress=False, pack=pack, expected_sha256=sha)
    assert again.hash == load_manifest(full).hash
    assert array_digests(bottle) == array_digests(full / "grasps" / "Bottle_w000_1.0.h5")
    assert (tmp_path / "grasps" / "Mug_04_1.0.h5").stat().st_mtime_ns == kept_stamp


def test_a_folder_of_another_build_is_refused(full_build: tuple[Path, Path, str], tmp_path: Path) -> None:
    _, pack, sha = full_build
    (tmp_path / "build.json").write_text(json.dumps({"seed": 99}))
    with pytest.raises(GraspBenchError, match="other settings"):
        restore_large_set(tmp_path, progress=False, pack=pack, expected_sha256=sha)


def test_a_pack_of_another_embedded_dataset_is_refused(full_build: tuple[Path, Path, str], tmp_path: Path) -> None:
    import h5py

    _, pack, _ = full_build
    other = tmp_path / "labels.h5"
    shutil.copy(pack, other)
    with h5py.File(other, "a") as f:
        manifest = json.loads(f.attrs["manifest"])
        manifest["build"]["embedded"] = "0" * 64
        f.attrs["manifest"] = json.dumps(manifest)
    with pytest.raises(GraspBenchError, match="another embedded dataset"):
        restore_large_set(tmp_path / "large", progress=False, pack=other, expected_sha256=None)


def _with_digest(pack: Path, out: Path, stem: str, key: str) -> Path:
    """A copy of `pack` whose digest of `stem`'s array `key` is another one's."""
    import h5py

    shutil.copy(pack, out)
    with h5py.File(out, "a") as f:
        i = list(f["stem"][()]).index(stem.encode())
        digests = json.loads(f["digest"][i])
        digests[key] = "0" * 64
        values = list(f["digest"][()])
        values[i] = json.dumps(digests, sort_keys=True).encode()
        del f["digest"]
        f.create_dataset("digest", data=values)
    return out


def test_drawn_arrays_another_machine_rounds_otherwise_are_kept_and_listed(full_build, tmp_path: Path) -> None:
    """Where this machine draws a cloud, SDF or view in other last bits than the build, the file
    is kept (labels exact) and `restore.json` names it; `exact` refuses it instead."""
    _, pack, _ = full_build
    other = _with_digest(pack, tmp_path / "labels.h5", "Book_w000_1.0", "views/points")
    restore_large_set(tmp_path / "large", progress=False, pack=other, expected_sha256=None)
    report = json.loads((tmp_path / "large" / REPORT_NAME).read_text())
    assert report == {"objects": 2, "identical": 1, "drawn_otherwise": {"Book_w000_1.0": ["views/points"]}}
    with pytest.raises(GraspBenchError, match="views/points differ"):
        restore_large_set(tmp_path / "exact", progress=False, pack=other, expected_sha256=None, exact=True)
    assert not (tmp_path / "exact" / "grasps" / "Book_w000_1.0.h5").exists()


def test_a_copied_array_that_differs_always_stops_the_restore(full_build, tmp_path: Path) -> None:
    _, pack, _ = full_build
    other = _with_digest(pack, tmp_path / "labels.h5", "Bottle_w000_1.0", "grasps/transforms")
    with pytest.raises(GraspBenchError, match="grasps/transforms differ"):
        restore_large_set(tmp_path / "large", progress=False, pack=other, expected_sha256=None)
    assert not (tmp_path / "large" / "manifest.json").exists()
