"""atomic_path: the target changes only when the writing block completes."""

import pytest

from grasp_bench.bench.atomic import atomic_dir, atomic_path


def test_replaces_the_file_on_success_and_keeps_it_on_failure(tmp_path):
    target = tmp_path / "sub" / "f.txt"
    with atomic_path(target) as tmp:
        tmp.write_text("new")
    assert target.read_text() == "new"
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("killed mid-write")
    assert target.read_text() == "new" and not tmp.exists()


def test_a_folder_is_replaced_whole_or_not_at_all(tmp_path):
    target = tmp_path / "report"
    with atomic_dir(target) as tmp:
        (tmp / "a.csv").write_text("1")
    with pytest.raises(OSError), atomic_dir(target) as tmp:
        (tmp / "a.csv").write_text("2")
        raise OSError(28, "No space left on device")
    assert [p.name for p in tmp_path.iterdir()] == ["report"] and (target / "a.csv").read_text() == "1"
    with atomic_dir(target) as tmp:
        (tmp / "b.csv").write_text("3")
    assert [p.name for p in target.iterdir()] == ["b.csv"]
