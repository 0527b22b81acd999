"""`grasp-bench data subset`: a dataset whose splits all list a few objects of another."""

import json
from pathlib import Path

import pytest

from grasp_bench.bench.cli import main
from grasp_bench.bench.data.manifest import load_manifest, subset_manifest


def test_subset_lists_the_objects_in_every_split(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "one"
    assert main(["data", "subset", "Mug_00_1.0", "Book_04_1.0", "--out", str(out)]) == 0
    subset = load_manifest(out)
    assert sorted(subset.split_names()) == ["id", "real", "train"]
    for split in subset.split_names():
        files = subset.open(split, load_extras=False)
        assert [f.object_id for f in files] == ["Mug_00_1.0", "Book_04_1.0"]
    source = load_manifest()
    assert subset.mesh_root.resolve() == source.mesh_root.resolve()
    assert subset.data["source"]["manifest_hash"] == source.hash
    # The per-object summaries come along, keyed by the paths the subset lists.
    assert set(subset.data["objects"]) == set(subset.data["splits"]["train"])
    assert subset.hash[:16] in capsys.readouterr().out


def test_subset_writes_only_its_manifest(tmp_path: Path) -> None:
    out = tmp_path / "one"
    main(["data", "subset", "Mug_00_1.0", "--out", str(out), "--splits", "train"])
    assert [p.name for p in out.iterdir()] == ["manifest.json"]
    assert list(json.loads((out / "manifest.json").read_text())["splits"]) == ["train"]


@pytest.mark.parametrize("objects, splits, message", [
    (["Nope_00_1.0"], ["train"], "no object 'Nope_00_1.0'"),
    (["Mug_00_1.0"], ["test"], "unknown split 'test'"),
    ([], ["train"], "at least one object"),
    (["Mug_00_1.0"], [], "at least one object and one split"),
])  # fmt: skip
def test_subset_refuses_bad_input(objects: list[str], splits: list[str], message: str) -> None:
    from grasp_bench.bench.data.acronym import DataFileError

    with pytest.raises(DataFileError, match=message):
        subset_manifest(load_manifest(), objects, splits)


def _dataset(root: Path) -> Path:
    """A copy of the embedded dataset's manifest (its files by absolute path), with its `ood` split."""
    source = load_manifest()
    data = {**source.data, "mesh_root": str(source.mesh_root),
            "splits": {s: [str(source.root / f) for f in fs] for s, fs in source.data["splits"].items()}}
    root.mkdir()
    (root / "manifest.json").write_text(json.dumps(data))
    return root


def test_subset_onto_its_source_or_another_dataset_is_refused_and_keeps_it(tmp_path: Path, capsys) -> None:
    source, other = _dataset(tmp_path / "source"), _dataset(tmp_path / "other")
    before = {p: (p / "manifest.json").read_bytes() for p in (source, other)}
    for out, message in ((source, "is the source dataset's folder"),
                         (other, "holds a dataset that `data subset` did not write")):
        assert main(["data", "subset", "Mug_00_1.0", "--data", str(source), "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err, err
    assert {p: (p / "manifest.json").read_bytes() for p in (source, other)} == before
    assert "ood" in load_manifest(source).data["splits"]


def test_subset_may_replace_a_subset_it_wrote(tmp_path: Path) -> None:
    out = tmp_path / "one"
    assert main(["data", "subset", "Mug_00_1.0", "--out", str(out)]) == 0
    assert main(["data", "subset", "Book_04_1.0", "--out", str(out)]) == 0
    assert [f.object_id for f in load_manifest(out).open("train", load_extras=False)] == ["Book_04_1.0"]
    assert main(["data", "subset", "Book_04_1.0", "--data", str(out), "--out", str(out)]) == 2  # its own source
