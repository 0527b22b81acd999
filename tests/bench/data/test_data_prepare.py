"""`grasp-bench data prepare`: a raw ACRONYM folder made into a dataset that train, sweep and
report read; its split by mesh; its checks, one line each.

The end-to-end test runs on the ACRONYM Mug (tests/fixtures/acronym) and a FleX-labelled Knife
(tests/fixtures/acronym-flex), with two more Mug "meshes" made in the test's folder by copying the
Mug's mesh under other ids (one of them at two scales), so that `train`, `val`, `id` and `ood`
all hold an object. The checks run on boxes written in ACRONYM's layout (cheap to prepare)."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import trimesh

from grasp_bench.bench import cli
from grasp_bench.bench.data import build_acronym_manifest, load_manifest, read_grasp_file
from grasp_bench.bench.data.acronym import DataFileError, parse_acronym_name
from grasp_bench.bench.data.manifest import acronym_splits, default_data_dir
from grasp_bench.bench.data.prepare import PrepareConfig, UnusableObjectError, prepare_dataset
from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.sim.objects import SimObject

DATA = Path(__file__).resolve().parents[2] / "fixtures"
MUG = "Mug_10f6e09036350e92b3f21f1137c3c347_0.0002682457830986903.h5"
KNIFE = "Knife_38c843d1075bd351e652fa812161367_0.016712266939760273.h5"
SMALL = dict(sdf_points=128, views=1, view_points=32)  # the arrays' sizes, kept small for speed


# -- the split ------------------------------------------------------------------------------------

def _names(meshes: dict[str, int], scales: int = 2) -> list[str]:
    """Synthetic ACRONYM names: `scales` files of each of `meshes[cat]` meshes per category."""
    return [f"grasps/{cat}_{cat.lower()}{m:03d}_{0.01 * (s + 1):g}.h5"
            for cat, n in meshes.items() for m in range(n) for s in range(scales)]  # fmt: skip


def _split_of(splits: dict[str, list[str]]) -> dict[tuple[str, str], set[str]]:
    """(category, mesh) -> the splits its files are in."""
    found: dict[tuple[str, str], set[str]] = {}
    for split, files in splits.items():
        for f in files:
            name = parse_acronym_name(f)
            found.setdefault((name.category, name.mesh), set()).add(split)
    return found


def test_every_scale_of_a_mesh_falls_in_one_split() -> None:
    files = _names({"Mug": 30, "Bowl": 12, "Bottle": 2, "Scissors": 1, "Donut": 3, "Hat": 2})
    splits = acronym_splits(files, seed=5, val_meshes=3)
    assert all(len(s) == 1 for s in _split_of(splits).values())
    by_split = {s: {parse_acronym_name(f).mesh for f in v} for s, v in splits.items()}
    assert len(by_split["id"]) == 3 + 1 + 1 and len(by_split["val"]) == 3  # round(0.1 n), >= 1 from 2 meshes
    assert len(by_split["ood"]) == 3 and not any("Hat" in f for v in splits.values() for f in v)
    assert "Scissors" in {parse_acronym_name(f).category for f in splits["train"]}  # one mesh: train
    assert len(splits["train"]) + len(splits["val"]) + len(splits["id"]) == 2 * (30 + 12 + 2 + 1)
    # Seeded and deterministic, whatever the order of the files and of the category lists.
    again = acronym_splits(files[::-1], seed=5, val_meshes=3)
    assert again == splits
    assert acronym_splits(files, seed=6, val_meshes=3)["id"] != splits["id"]
    shuffled = acronym_splits(files, id_categories=("Mug", "Bowl", "Bottle", "Scissors"),
                              ood_categories=("Donut",), seed=5, val_meshes=3)  # fmt: skip
    assert shuffled == acronym_splits(files, id_categories=("Scissors", "Bottle", "Bowl", "Mug"),
                                      ood_categories=("Donut",), seed=5, val_meshes=3)  # fmt: skip


def test_val_never_takes_a_categorys_last_training_mesh() -> None:
    files = _names({"Mug": 3, "Bowl": 1}, scales=1)  # Mug: 1 id, 2 train; Bowl: 1 train
    splits = acronym_splits(files, ("Mug", "Bowl"), (), val_meshes=10)
    cats = {s: sorted(parse_acronym_name(f).category for f in v) for s, v in splits.items()}
    assert cats == {"train": ["Bowl", "Mug"], "val": ["Mug"], "id": ["Mug"], "ood": []}


def test_a_test_folders_files_go_whole_to_id_and_ood_and_share_no_mesh() -> None:
    files = _names({"Mug": 6, "Hat": 1})
    tests = [f"grasps/Mug_t{m}_0.01.h5" for m in range(3)] + ["grasps/Hat_t9_0.01.h5", "grasps/Box_t5_0.01.h5"]
    splits = acronym_splits(files, ("Mug",), ("Hat",), held_out_fraction=0.0, val_meshes=1, test_files=tests)
    assert splits["id"] == sorted(tests[:3])  # a fraction of 0 holds out none of the download
    assert len(splits["train"]) + len(splits["val"]) == 12 and len(splits["val"]) == 2
    assert splits["ood"] == sorted([f for f in files if "Hat" in f] + [tests[3]])  # Box: in no list
    held = acronym_splits(files, ("Mug",), ("Hat",), held_out_fraction=0.5, test_files=tests)
    assert len(held["id"]) == 3 + 2 * 3  # the fraction still splits the download's own meshes
    with pytest.raises(DataFileError, match=r"1 meshes are both in the training folder and a test folder \(first: Mug_mug002\)"):
        acronym_splits(files, ("Mug",), ("Hat",), test_files=["grasps/Mug_mug002_0.5.h5"])


def test_data_info_acronym_splits_by_mesh(tmp_path: Path) -> None:
    grasps = tmp_path / "acr" / "grasps"
    grasps.mkdir(parents=True)
    for f in _names({"Mug": 20, "Donut": 2}, scales=3):
        (tmp_path / "acr" / f).touch()
    m = build_acronym_manifest(tmp_path / "acr", seed=1)
    assert all(len(s) == 1 for s in _split_of(m.data["splits"]).values())
    assert len(m.data["splits"]["id"]) == 2 * 3 and "val" not in m.data["splits"]


# -- boxes in ACRONYM's layout, for the checks ----------------------------------------------------

def _box_file(root: Path, name: str, *, mesh: trimesh.Trimesh | None = None,
              stored_scale: float | None = None, write_mesh: bool = True) -> Path:
    """`root/grasps/<name>.h5` and its mesh `meshes/<Category>/<id>.obj` in raw units (metres
    divided by the name's scale): a 6 x 4 x 10 cm box (or `mesh`, in metres) with grasps across
    its 4 cm side."""
    parsed = parse_acronym_name(f"{name}.h5")
    scale = parsed.scale
    mesh = trimesh.creation.box((0.06, 0.04, 0.10)) if mesh is None else mesh
    rel = f"meshes/{parsed.category}/{parsed.mesh}.obj"
    if write_mesh:
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        raw = mesh.copy()
        raw.apply_scale(1.0 / scale)
        raw.export(root / rel)
    poses = np.tile(np.eye(4), (6, 1, 1))
    poses[:, :3, :3] = [[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]
    poses[:, 0, 3] = 0.10
    poses[:, 2, 3] = np.linspace(-0.03, 0.03, 6)
    path = root / "grasps" / f"{name}.h5"
    path.parent.mkdir(parents=True, exist_ok=True)
    with h5py.File(path, "w") as f:
        f["object/file"] = rel
        f["object/scale"] = scale if stored_scale is None else stored_scale
        f["object/mass"] = 0.036
        f["object/friction"] = 1.0
        f["grasps/transforms"] = poses
        f["grasps/qualities/flex/object_in_gripper"] = np.r_[np.ones(4), np.zeros(2)].astype(np.int64)
    return path


def _open_box() -> trimesh.Trimesh:
    box = trimesh.creation.box((0.06, 0.04, 0.10))
    return trimesh.Trimesh(box.vertices, box.faces[:-1], process=False)  # one triangle missing


def test_each_unusable_object_is_skipped_with_its_reason_in_one_line(tmp_path: Path, monkeypatch) -> None:
    src = tmp_path / "acr"
    _box_file(src, "Box_good_0.01")
    _box_file(src, "Box_nomesh_0.01", write_mesh=False)
    _box_file(src, "Box_open_0.01", mesh=_open_box())
    _box_file(src, "Box_huge_1.0", mesh=trimesh.creation.box((6.0, 4.0, 10.0)))
    _box_file(src, "Box_tiny_0.01", mesh=trimesh.creation.box((0.006, 0.004, 0.008)))
    _box_file(src, "Box_dense_0.01", mesh=trimesh.creation.icosphere(subdivisions=3, radius=0.05))
    monkeypatch.setattr("grasp_bench.sim.inputs.PYBULLET_MAX_VERTICES", 300)  # the icosphere has 642
    messages: list[str] = []
    result = prepare_dataset(src, tmp_path / "out", PrepareConfig(id_categories=("Box",), val_meshes=0, **SMALL),
                             progress=False, on_skip=messages.append)  # fmt: skip
    reasons = {parse_acronym_name(rel).mesh: reason for rel, (reason, _) in result.skipped.items()}
    assert reasons == {"nomesh": "mesh not found", "open": "not watertight", "huge": "size",
                       "tiny": "size", "dense": "simulator limits"}  # fmt: skip
    assert len(messages) == 5 and all("\n" not in m for m in messages)
    text = {mesh: next(m for m in messages if f"Box_{mesh}_" in m) for mesh in reasons}
    assert "mesh named by key 'object/file' not found" in text["nomesh"]
    assert "is not watertight" in text["open"]
    assert "largest extent 10 m at scale 1 is outside 1 cm - 1 m" in text["huge"]
    assert "largest extent 0.008 m" in text["tiny"]
    assert "exceed pybullet's limit" in text["dense"] and text["dense"].endswith("simplify the mesh")
    m = result.manifest
    assert [Path(f).stem for v in m.data["splits"].values() for f in v] == ["Box_good_0.01"]
    assert m.data["skipped"]["grasps/Box_open_0.01.h5"] == "not watertight"
    assert result.skip_counts() == {"mesh not found": 1, "not watertight": 1, "simulator limits": 1, "size": 2}
    assert issubclass(UnusableObjectError, DataFileError)
    only_bad = tmp_path / "bad"
    _box_file(only_bad, "Box_open_0.01", mesh=_open_box())
    with pytest.raises(DataFileError, match=r"no object could be prepared \(1 skipped\); the first: .*not watertight"):
        prepare_dataset(only_bad, tmp_path / "out2", PrepareConfig(id_categories=("Box",)), progress=False)


def test_cli_prepares_resumes_and_refuses_in_one_line(tmp_path: Path, capsys, monkeypatch) -> None:
    src = tmp_path / "acr"
    for name in ("Box_a_0.01", "Box_a_0.012", "Box_b_0.01", "Ball_c_0.01"):
        _box_file(src, name)
    _box_file(src, "Ball_open_0.01", mesh=_open_box())
    before = {p: p.read_bytes() for p in src.rglob("*") if p.is_file()}
    argv = ["data", "prepare", str(src), "--out", str(tmp_path / "out"), "--id-categories", "Box",
            "--ood-categories", "Ball", "--val-meshes", "0", "--no-progress"]  # fmt: skip
    assert cli.main([*argv, "--workers", "2"]) == 0
    out, err = capsys.readouterr()
    assert "train 1, val 0, id 2, ood 1 objects; 4 prepared now, 0 already there" in out
    assert "warning: skipped" in err and "Ball_open_0.01.h5" in err
    assert "skipped 1 objects (1 not watertight)" in err
    assert {p: p.read_bytes() for p in src.rglob("*") if p.is_file()} == before  # the source is only read
    m = load_manifest(tmp_path / "out")
    assert _split_of(m.data["splits"])[("Box", "a")] == {"id"}  # both scales

    # Resumed: nothing made again. In one process: the same arrays as the two workers made.
    assert cli.main(argv) == 0
    assert "0 prepared now, 4 already there" in capsys.readouterr().out
    parallel = read_grasp_file(tmp_path / "out" / "grasps" / "Box_a_0.012.h5", tmp_path / "out")
    shutil.rmtree(tmp_path / "out" / "grasps")
    assert cli.main(argv) == 0
    capsys.readouterr()
    serial = read_grasp_file(tmp_path / "out" / "grasps" / "Box_a_0.012.h5", tmp_path / "out")
    assert serial.extras["sdf/values"].shape == (2048,) and serial.extras["views/points"].shape == (4, 512, 3)
    assert all(np.array_equal(serial.extras[k], parallel.extras[k]) for k in serial.extras)
    assert load_manifest(tmp_path / "out").hash == m.hash

    for bad, message in [
        (["--out", str(src)], "is the ACRONYM folder itself"),
        (["--seed", "1"], "was made with other settings (seed differ)"),
        (["--id-categories", "Cup", "--ood-categories", ""], "no grasp file of the listed categories"),
        (["--held-out-fraction", "1.5"], "--held-out-fraction must be in [0, 1]"),
        (["--workers", "0"], "--workers must be >= 1"),
    ]:
        assert cli.main([*argv, *bad]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err, err
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "manifest.json").write_text("{}")
    assert cli.main([*argv, "--out", str(tmp_path / "other")]) == 2
    assert "holds a dataset but no prepare.json" in capsys.readouterr().err


def test_cli_adds_test_folders_objects_to_id_and_ood_only(tmp_path: Path, capsys) -> None:
    src, test = tmp_path / "acr", tmp_path / "acr-test"
    for name in ("Box_a_0.01", "Box_a_0.012", "Box_b_0.01", "Ball_c_0.01"):
        _box_file(src, name)
    for name in ("Box_t_0.01", "Ball_u_0.01"):
        _box_file(test, name)
    argv = ["data", "prepare", str(src), "--test", str(test), "--out", str(tmp_path / "out"),
            "--id-categories", "Box", "--ood-categories", "Ball", "--val-meshes", "0", "--no-progress"]  # fmt: skip
    assert cli.main(argv) == 0
    assert "train 3, val 0, id 1, ood 2 objects; 6 prepared now" in capsys.readouterr().out
    m = load_manifest(tmp_path / "out")
    assert m.data["splits"]["id"] == ["grasps/Box_t_0.01.h5"]
    assert m.data["name"] == "acronym:acr+acronym:acr-test"
    g = read_grasp_file(tmp_path / "out" / "grasps" / "Ball_u_0.01.h5", tmp_path / "out")
    assert g.mesh_file == tmp_path / "out" / "meshes" / "Ball" / "u.obj" and g.mesh_file.is_file()

    _box_file(test, "Box_b_0.02")  # mesh b is a training mesh: refused, whatever its scale
    assert cli.main(argv) == 2
    assert "1 meshes are both in the training folder and a test folder (first: Box_b)" in capsys.readouterr().err
    (test / "grasps" / "Box_b_0.02.h5").unlink()
    _box_file(test, "Box_a_0.01")
    assert cli.main(argv) == 2
    assert "grasps/Box_a_0.01.h5 is in both" in capsys.readouterr().err


def test_the_scale_is_the_file_names_and_must_agree_with_the_stored_one(tmp_path: Path) -> None:
    ok = _box_file(tmp_path, "Box_a_0.0123456789", stored_scale=0.0123457)  # rounded when stored
    assert read_grasp_file(ok).scale == 0.0123456789
    bad = _box_file(tmp_path, "Box_b_0.02", stored_scale=0.01)
    with pytest.raises(DataFileError, match=r"'object/scale' \(0.01\) disagrees with the scale in the file name \(0.02\)"):
        read_grasp_file(bad)


# -- ACRONYM files end to end: prepare -> train -> sweep -> report -------------------------------

def _clone(src: Path, mesh_id: str, scale_factor: float = 1.0) -> None:
    """Another Mug "mesh": the Mug's mesh file under `mesh_id`, its h5 at `scale_factor` times
    the scale (grasp translations scaled alike)."""
    mug = src / "grasps" / MUG
    old = parse_acronym_name(mug)
    shutil.copyfile(src / "meshes" / "Mug" / f"{old.mesh}.obj", src / "meshes" / "Mug" / f"{mesh_id}.obj")
    scale = old.scale * scale_factor
    path = src / "grasps" / f"Mug_{mesh_id}_{scale!r}.h5"
    shutil.copyfile(mug, path)
    with h5py.File(path, "a") as f:
        f["object/file"][()] = f"meshes/Mug/{mesh_id}.obj"
        f["object/scale"][()] = scale
        f["grasps/transforms"][:, :3, 3] *= scale_factor


@pytest.fixture(scope="module")
def prepared(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("acronym_prepare")
    src = root / "acr"
    shutil.copytree(DATA / "acronym" / "grasps", src / "grasps")
    shutil.copytree(DATA / "acronym" / "meshes", src / "meshes")
    shutil.copyfile(DATA / "acronym-flex" / "grasps" / KNIFE, src / "grasps" / KNIFE)
    shutil.copytree(DATA / "acronym-flex" / "meshes" / "Knife", src / "meshes" / "Knife")
    _clone(src, "aaaa")
    _clone(src, "aaaa", 1.1)
    _clone(src, "bbbb")
    config = PrepareConfig(id_categories=("Mug",), ood_categories=("Knife",), val_meshes=1, **SMALL)
    prepare_dataset(src, root / "out", config, progress=False)
    return src, root / "out"


def test_prepared_files_are_the_source_plus_the_embedded_datasets_arrays(prepared) -> None:
    src, out = prepared
    m = load_manifest(out)
    assert sorted(m.split_names()) == ["id", "ood", "train", "val"]
    assert all(len(s) == 1 for s in _split_of(m.data["splits"]).values())
    assert sum(len(v) for v in m.data["splits"].values()) == 5
    with h5py.File(src / "grasps" / MUG) as a, h5py.File(out / "grasps" / MUG) as b:
        for key in ("grasps/transforms", "grasps/qualities/flex/object_in_gripper", "object/mass"):
            assert np.array_equal(a[key][()], b[key][()])
    g = read_grasp_file(out / "grasps" / MUG, out)
    assert g.label_source == "flex" and g.scale == parse_acronym_name(MUG).scale
    embedded = read_grasp_file(next((default_data_dir() / "grasps").glob("*.h5")))
    assert sorted(g.extras) == sorted(embedded.extras)
    for key, value in g.extras.items():
        assert value.dtype == embedded.extras[key].dtype, key
    assert g.extras["cloud/points"].shape == embedded.extras["cloud/points"].shape
    assert g.extras["views/observed"].shape == (1, 2000) and g.extras["views/observed"].any()
    inside = g.extras["sdf/values"] < 0
    assert 0 < inside.mean() < 1  # a watertight solid: some samples in, most out
    digest = hashlib.sha256((src / "meshes" / "Mug" / "aaaa.obj").read_bytes()).hexdigest()
    assert hashlib.sha256((out / "meshes" / "Mug" / "aaaa.obj").read_bytes()).hexdigest() == digest


def test_prepared_acronym_trains_sweeps_and_reports(prepared, tmp_path: Path, capsys) -> None:
    _, out = prepared
    ckpt = tmp_path / "ckpt" / "graspmf.pt"
    assert cli.main(["train", "graspmf", "--data", str(out), "--out", str(ckpt), "--steps", "2",
                     "--objects-per-batch", "1", "--grasps-per-object", "4", "--no-progress"]) == 0  # fmt: skip
    curve = ckpt.with_name("graspmf.validation.csv")
    assert curve.is_file() and "T1_within" in curve.read_text()
    from grasp_bench.methods.common.validation import validation_split

    assert validation_split(load_manifest(out)) == "val"  # held-out shapes, not the training objects
    run = tmp_path / "run"
    assert cli.main(["sweep", "--methods", "graspmf,oracle", "--checkpoints", str(ckpt.parent), "--data", str(out),
                     "--split", "id,ood", "--objects", "1", "--grasps", "3", "--T", "1", "--latency-repeats", "1",
                     "--workers", "1", "--out", str(run), "--no-progress"]) == 0  # fmt: skip
    assert cli.main(["report", "--run", str(run), "--no-recording"]) == 0
    assert (run / "report").is_dir() and any((run / "report").iterdir())
    capsys.readouterr()
    assert cli.main(["data", "info", "--data", str(out)]) == 0
    info = capsys.readouterr().out
    assert f"[val] {len(load_manifest(out).data['splits']['val'])} objects" in info


def test_prepared_manifest_records_what_made_it(prepared) -> None:
    _, out = prepared
    m = load_manifest(out)
    assert m.data["prepare"] == json.loads((out / "prepare.json").read_text())
    assert m.data["categories"] == {"id": ["Mug"], "ood": ["Knife"]} and m.data["val_meshes"] == 1
    with pytest.raises(GraspBenchError, match="other settings"):
        prepare_dataset(prepared[0], out, PrepareConfig(id_categories=("Mug",), **SMALL, seed=2), progress=False)


# -- hostile folders: each object skipped in one line, the rest prepared ---------------------------

def _stl_of_faces(path: Path, n: int) -> None:
    """A binary STL of `n` thin triangles in a stack 1 mm tall, written in one call (fast at 10^6)."""
    record = np.dtype([("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    faces = np.zeros(n, record)
    faces["v"] = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 2.0, 0.0]], np.float32)
    faces["v"][:, :, 2] += np.linspace(0.0, 0.1, n, dtype=np.float32)[:, None]
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as f:
        f.write(b"\0" * 80 + np.uint32(n).tobytes() + faces.tobytes())


def _hostile_folder(src: Path) -> dict[str, str]:
    """An ACRONYM folder of one good box and one object per way a file can be hostile;
    file name -> the text its one-line skip message must hold."""
    _box_file(src, "Box_good_0.01")
    long_name = "Box_" + "l" * 230 + "_0.01"  # with atomic writes' temporary suffix: over 255 bytes
    _box_file(src, long_name)
    loop = src / "grasps" / "Box_loop_0.01.h5"
    loop.symlink_to("loop.b")
    (src / "grasps" / "loop.b").symlink_to(loop.name)
    _box_file(src, "Box_dir_0.01", write_mesh=False)
    (src / "meshes" / "Box" / "dir.obj").mkdir(parents=True)
    _box_file(src, "Box_empty_0.01", write_mesh=False)
    (src / "meshes" / "Box" / "empty.obj").write_text("")
    box = trimesh.creation.box((0.06, 0.04, 0.10))
    _box_file(src, "Box_twofold_0.01", mesh=trimesh.Trimesh(box.vertices, np.vstack([box.faces, box.faces[:2]]),
                                                           process=False))  # fmt: skip
    big = _box_file(src, "Box_big_0.01", write_mesh=False)
    _stl_of_faces(src / "meshes" / "Box" / "big.stl", 1_000_000)
    poses = {"nan": np.nan, "scaled": 2.0}
    for name, value in poses.items():
        path = _box_file(src, f"Box_{name}_0.01")
        with h5py.File(path, "a") as f:
            f["grasps/transforms"][0, 0, 0] = value
    for name, key, value in [("nolabel", "grasps/qualities/flex/object_in_gripper", None),
                             ("shape", "grasps/transforms", np.zeros((6, 3, 4))),
                             ("latin", "object/file", np.bytes_(b"meshes/Box/caf\xe9.obj"))]:  # fmt: skip
        path = _box_file(src, f"Box_{name}_0.01")
        with h5py.File(path, "a") as f:
            del f[key]
            if value is not None:
                f[key] = value
    with h5py.File(big, "a") as f:
        del f["object/file"]
        f["object/file"] = "meshes/Box/big.stl"
    (src / "grasps" / os.fsdecode(b"Box_caf\xe9_0.01.h5")).write_bytes((src / "grasps" / "Box_good_0.01.h5").read_bytes())
    return {
        "Box_loop_0.01.h5": "grasp file is a symbolic-link loop",
        "Box_dir_0.01.h5": "named by key 'object/file' is a folder, not a file",
        "Box_empty_0.01.h5": "holds no triangles",
        "Box_twofold_0.01.h5": "is not watertight",
        "Box_big_0.01.h5": "1000000 faces exceed pybullet's limit",
        "Box_nan_0.01.h5": "1 of 6 poses in 'grasps/transforms' are not finite rigid transforms",
        "Box_scaled_0.01.h5": "1 of 6 poses in 'grasps/transforms' are not finite rigid transforms",
        "Box_nolabel_0.01.h5": "missing key 'grasps/qualities/{flex,pybullet}/object_in_gripper'",
        "Box_shape_0.01.h5": "has shape (6, 3, 4), want (n, 4, 4)",
        "Box_latin_0.01.h5": "key 'object/file' is not UTF-8 text",
        "Box_caf\\xe9_0.01.h5": "the file name is not UTF-8",
    }


def test_hostile_files_are_each_skipped_in_one_line_and_the_rest_prepared(tmp_path: Path, monkeypatch) -> None:
    src = tmp_path / "acr"
    expected = _hostile_folder(src)
    built: list[str] = []
    real_from_mesh = SimObject.from_mesh
    monkeypatch.setattr(SimObject, "from_mesh", lambda mesh, **kw: built.append(kw["name"]) or real_from_mesh(mesh, **kw))
    messages: list[str] = []
    started = time.monotonic()
    result = prepare_dataset(src, tmp_path / "out", PrepareConfig(id_categories=("Box",), ood_categories=(),
                             val_meshes=0, **SMALL), progress=False, on_skip=messages.append)  # fmt: skip
    assert time.monotonic() - started < 20
    assert sorted(Path(rel).name for rel in result.skipped) == sorted(expected)
    assert len(messages) == len(expected) and all("\n" not in m for m in messages)
    for name, text in expected.items():
        assert text in next(m for m in messages if name in m), name
    assert not any("big.stl" in name for name in built)  # refused before the simulator's checks
    assert result.skipped["grasps/Box_big_0.01.h5"][0] == "simulator limits"
    m = load_manifest(tmp_path / "out")  # JSON, UTF-8, with the two usable objects
    listed = sorted(Path(f).stem[:8] for v in m.data["splits"].values() for f in v)
    assert listed == ["Box_good", "Box_llll"] and "grasps/Box_caf\\xe9_0.01.h5" in m.data["skipped"]
    assert not [p for p in (tmp_path / "out").rglob("*") if p.name.endswith(".tmp")]  # nothing half-written


def test_an_out_folder_inside_the_source_prepares_and_resumes(tmp_path: Path) -> None:
    src = tmp_path / "acr"
    _box_file(src, "Box_a_0.01")
    config = PrepareConfig(id_categories=("Box",), ood_categories=(), val_meshes=0, **SMALL)
    for out in (src / "prepared", src / "grasps" / "prepared", src / "meshes"):
        first = prepare_dataset(src, out, config, progress=False)
        again = prepare_dataset(src, out, config, progress=False)
        assert (first.prepared, again.prepared, again.reused) == (1, 0, 1)
        assert again.manifest.hash == first.manifest.hash
    assert sorted(p.name for p in (src / "grasps").iterdir()) == ["Box_a_0.01.h5", "prepared"]
