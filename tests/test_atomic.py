"""atomic_path: the target changes only when the writing block completes."""

import pytest

from grasp_bench.bench.atomic import atomic_path


def test_replaces_the_file_on_success_and_keeps_it_on_failure(tmp_path):
    target = tmp_path / "sub" / "f.txt"
    with atomic_path(target) as tmp:
        tmp.write_text("new")
    assert target.read_text() == "new"
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("killed mid-write")
    assert target.read_text() == "new" and not tmp.exists()
