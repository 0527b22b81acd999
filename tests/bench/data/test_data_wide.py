"""The wide shape mode and the large training set: the narrow mode still makes the shipped
objects, every wide generator makes sound solids, the large plan keeps the
embedded id/ood/real objects, and a two-object training-set build copies and labels."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

from grasp_bench.bench.cli import main
from grasp_bench.bench.data import load_manifest, load_mesh, read_grasp_file
from grasp_bench.bench.data.build import (
    LARGE_TRAIN_CANDIDATES,
    LARGE_TRAIN_INSTANCES,
    BuildConfig,
    ObjectSpec,
    object_rng,
    source_mesh,
    build_dataset,
    plan_objects,
)
from grasp_bench.bench.data.label import simulator_fingerprint
from grasp_bench.bench.data.acronym import DataFileError
from grasp_bench.bench.data.manifest import default_data_dir, train_data_dir
from grasp_bench.bench.data.shapes import ID_FAMILIES, make_object
from grasp_bench.bench.data.shapes_wide import WIDE_FAMILIES

EMBEDDED = default_data_dir()
REVOLVED = [ObjectSpec("Cup", 4, "id"), ObjectSpec("Bottle", 4, "id"), ObjectSpec("Donut", 0, "ood")]
BOOLEAN = [ObjectSpec("Mug", 4, "id"), ObjectSpec("Scissors", 4, "id"),
           ObjectSpec("Book", 1, "train"), ObjectSpec("Laptop", 1, "ood")]  # fmt: skip


def _narrow(spec: ObjectSpec) -> tuple[trimesh.Trimesh, Path]:
    mesh, _ = source_mesh(spec, object_rng(BuildConfig(), spec))
    return mesh, EMBEDDED / "meshes" / spec.category / f"{spec.stem}.obj"


@pytest.mark.parametrize("spec", REVOLVED, ids=lambda s: s.stem)
def test_narrow_mode_makes_the_shipped_revolved_meshes_byte_for_byte(spec: ObjectSpec) -> None:
    mesh, shipped = _narrow(spec)
    assert mesh.export(file_type="obj", include_normals=False, digits=7) == shipped.read_text()


@pytest.mark.parametrize("spec", BOOLEAN, ids=lambda s: s.stem)
def test_narrow_mode_makes_the_shipped_boolean_solids(spec: ObjectSpec, tmp_path: Path) -> None:
    """manifold3d's triangulation of a boolean result differs between builds of the library, so
    these compare the solid as written (7 digits): same volume and box, each surface's vertices
    on the other. A changed draw moves them by millimetres."""
    made, shipped = _narrow(spec)
    (tmp_path / "m.obj").write_text(made.export(file_type="obj", include_normals=False, digits=7))
    mesh, ref = load_mesh(tmp_path / "m.obj"), load_mesh(shipped)
    assert mesh.volume == pytest.approx(ref.volume, rel=1e-8)
    assert np.allclose(mesh.bounds, ref.bounds, atol=1e-7)
    for a, b in ((mesh, ref), (ref, mesh)):
        assert np.abs(trimesh.proximity.signed_distance(b, a.vertices)).max() < 1e-6


def test_embedded_plan_and_record_are_unchanged() -> None:
    m = load_manifest(EMBEDDED)
    specs = plan_objects(BuildConfig())
    for split in ("train", "id", "ood", "real"):
        assert sorted(f"grasps/{s.stem}.h5" for s in specs if s.split == split) == m.data["splits"][split]
    stamp = {**BuildConfig().stamp(), "simulator": simulator_fingerprint()}
    assert stamp == json.loads((EMBEDDED / "build.json").read_text()) == m.data["build"]


@pytest.mark.parametrize("category", sorted(WIDE_FAMILIES))
def test_wide_generators_make_sound_solids(category: str) -> None:
    extents = []
    for seed in range(20):
        mesh = make_object(category, np.random.default_rng([seed, 99]), wide=True)  # checks watertight
        assert mesh.volume > 0 and abs(mesh.bounds[0, 2]) < 1e-9, (category, seed)
        extents.append(np.sort(mesh.extents))
    ext = np.array(extents)
    assert ext.min() >= 0.002 and ext.max() <= 0.4, category
    assert ext[:, 0].max() <= 0.14, category  # a thin side or a rim for an 8 cm hand
    assert np.ptp(ext, axis=0).max() > 0.01, category  # the seeds do vary the size


def test_wide_mode_is_another_stream() -> None:
    a = make_object("Cup", np.random.default_rng(3))
    b = make_object("Cup", np.random.default_rng(3), wide=True)
    assert set(ID_FAMILIES) == set(WIDE_FAMILIES)
    assert not np.array_equal(a.bounds, b.bounds)
    with pytest.raises(KeyError):
        make_object("Donut", np.random.default_rng(0), wide=True)


def test_large_plan_keeps_the_embedded_test_objects() -> None:
    specs = plan_objects(BuildConfig(wide_instances=LARGE_TRAIN_INSTANCES))
    train = [s for s in specs if s.split == "train"]
    assert len(train) >= 300 and all(s.wide for s in train)
    assert {s.category for s in train} == set(ID_FAMILIES)
    m = load_manifest(EMBEDDED)
    held = {f"grasps/{s.stem}.h5" for s in specs if s.split != "train"}
    assert not held & {f"grasps/{s.stem}.h5" for s in train}
    assert len({s.stem for s in train}) == len(train)
    for split in ("id", "ood", "real"):
        assert sorted(f"grasps/{s.stem}.h5" for s in specs if s.split == split) == m.data["splits"][split]


CONFIG = BuildConfig(seed=7, candidates=16, sdf_points=256, views=2, view_points=64, wide_instances=1)
SPECS = [ObjectSpec("CellPhone", 0, "train", wide=True), ObjectSpec("Book", 0, "train", wide=True),
         ObjectSpec("Mug", 4, "id"), ObjectSpec("blob004", 0, "real")]  # fmt: skip


def test_tiny_training_set_build(tmp_path: Path) -> None:
    m = build_dataset(tmp_path, CONFIG, progress=False, specs=SPECS)
    assert m.data["splits"]["train"] == ["grasps/Book_w000_1.0.h5", "grasps/CellPhone_w000_1.0.h5"]
    assert m.data["build"]["wide_instances"] == 1
    assert m.data["build"]["embedded"] == load_manifest(EMBEDDED).hash
    for rel in m.data["splits"]["train"]:
        g = read_grasp_file(tmp_path / rel)
        assert g.label_source == "pybullet" and 0 < len(g.success) <= 16 and g.success.any()
        assert g.extras["cloud/points"].shape == (1024, 3) and g.mesh().is_watertight
    for rel, mesh in (("grasps/Mug_04_1.0.h5", "meshes/Mug/Mug_04_1.0.obj"),
                      ("grasps/blob004_00_1.0.h5", "meshes/blob004/blob004_00_1.0.obj")):  # fmt: skip
        assert (tmp_path / rel).read_bytes() == (EMBEDDED / rel).read_bytes()
        assert (tmp_path / mesh).read_bytes() == (EMBEDDED / mesh).read_bytes()
    h5 = tmp_path / "grasps" / "Book_w000_1.0.h5"
    stamp = h5.stat().st_mtime_ns
    again = build_dataset(tmp_path, CONFIG, progress=False, specs=SPECS)
    assert h5.stat().st_mtime_ns == stamp and again.hash == m.hash  # resumed, nothing rebuilt


def test_cli_names_the_large_set(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["data", "build", "--train-set", "large", "--objects-per-category", "3",
                 "--out", str(tmp_path)]) == 2  # fmt: skip
    assert "--wide-instances" in capsys.readouterr().err
    missing = tmp_path / "large"
    with pytest.raises(DataFileError) as caught:
        train_data_dir("large", missing)
    assert f"grasp-bench data restore --out {missing}" in str(caught.value)
    assert f"grasp-bench data build --train-set large --out {missing}" in str(caught.value)


def test_each_set_has_its_candidate_default() -> None:
    from grasp_bench.bench.cli.data_cmd import _build_config
    from grasp_bench.bench.cli import build_parser

    def config(*argv: str) -> BuildConfig:
        return _build_config(build_parser().parse_args(["data", "build", *argv]))

    assert config().candidates == BuildConfig.candidates
    assert config("--train-set", "large").candidates == LARGE_TRAIN_CANDIDATES
    assert config("--train-set", "large", "--candidates", "40").candidates == 40
