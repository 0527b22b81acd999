"""`grasp-bench train` defaults: the shipped recipe (the large training set), restored from the
shipped labels when that set is missing, and a default output in a runs folder, never over a
shipped checkpoint.

The method's `train` is replaced by a spy: these tests check what the command passes to it, not
training itself (tests/methods/test_train.py trains)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from grasp_bench.bench import cli
from grasp_bench.bench.core import registry
from grasp_bench.bench.data.manifest import LARGE_SET_BUILD_MINUTES, LARGE_SET_RESTORE_MINUTES, MANIFEST_NAME
from grasp_bench.bench.core.paths import checkpoint_dir

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture
def spy(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> list:
    """Every `TrainOptions` that `grasp-bench train graspmf` hands the trainer; the working folder
    is `tmp_path` and the cache (where the large set lives) `tmp_path/cache`, empty."""
    seen: list = []
    cls = registry.load_class("graspmf")
    monkeypatch.setattr(cls, "train", classmethod(lambda c, options: seen.append(options) or options.out))
    monkeypatch.setenv("GRASP_BENCH_CACHE", str(tmp_path / "cache"))
    monkeypatch.chdir(tmp_path)
    return seen


def _large_set(tmp_path: Path) -> Path:
    root = tmp_path / "cache" / "data" / "large"
    root.mkdir(parents=True)
    (root / MANIFEST_NAME).write_text("{}")
    return root


def test_without_the_large_set_train_restores_it_first(spy, tmp_path, monkeypatch, capsys):
    from grasp_bench.bench.data import restore

    restored = []

    def fake_restore(out, workers=1, progress=True, **_):
        restored.append((Path(out), progress))
        _large_set(tmp_path)

    monkeypatch.setattr(restore, "restore_large_set", fake_restore)
    assert cli.main(["train", "graspmf", "--steps", "10", "--no-progress"]) == 0
    large = tmp_path / "cache" / "data" / "large"
    assert restored == [(large, False)] and spy[0].data == large
    assert f"restoring it from the shipped labels (about {LARGE_SET_RESTORE_MINUTES} min" in capsys.readouterr().out
    assert cli.main(["train", "graspmf", "--steps", "10", "--no-progress"]) == 0
    assert len(restored) == 1  # there now: trained on, not restored again


def test_a_damaged_labels_pack_stops_train_in_one_line(spy, monkeypatch, capsys):
    from grasp_bench.bench.data import restore

    monkeypatch.setattr(restore, "LABELS_SHA256", "f" * 64)
    assert cli.main(["train", "graspmf", "--steps", "10", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "damaged" in err and not spy


@pytest.mark.parametrize(("argv", "message"), [
    (["--keep-steps", "5000,2500"], "--keep-steps must be increasing, got 5000,2500"),
    (["--keep-steps", "2500,20000"], "--keep-steps must lie in 1..10000 (the run's --steps), got 2500,20000"),
    (["--steps", "100", "--keep-steps", "50,150"], "--keep-steps must lie in 1..100 (the run's --steps)"),
])  # fmt: skip
def test_a_bad_kept_step_list_is_one_line_before_any_restore(spy, monkeypatch, capsys, argv, message):
    from grasp_bench.bench.data import restore

    monkeypatch.setattr(restore, "restore_large_set", lambda *a, **k: pytest.fail("restored"))
    assert cli.main(["train", "graspmf", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and not spy


def test_kept_steps_reach_the_trainer(spy, tmp_path):
    _large_set(tmp_path)
    assert cli.main(["train", "graspmf", "--steps", "40", "--keep-steps", "10,20,40", "--no-progress"]) == 0
    assert spy[0].keep_steps == (10, 20, 40)


def test_the_default_training_set_is_the_large_one(spy, tmp_path):
    large = _large_set(tmp_path)
    assert cli.main(["train", "graspmf", "--no-progress"]) == 0
    assert spy[0].data == large


def test_embedded_and_data_stay_available(spy, tmp_path):
    assert cli.main(["train", "graspmf", "--train-set", "embedded", "--no-progress"]) == 0
    other = tmp_path / "mine"
    assert cli.main(["train", "graspmf", "--data", str(other), "--no-progress"]) == 0
    assert [options.data for options in spy] == [None, other]


def test_the_default_out_is_a_runs_folder_never_a_shipped_checkpoint(spy, tmp_path, capsys):
    _large_set(tmp_path)
    assert cli.main(["train", "graspmf"]) == 0
    assert cli.main(["train", "graspmf", "--observation", "partial"]) == 0
    assert [o.out for o in spy] == [Path("runs/train/graspmf.pt"), Path("runs/train/partial/graspmf.pt")]
    shipped = checkpoint_dir().resolve()
    assert not any((tmp_path / o.out).resolve().is_relative_to(shipped) for o in spy)
    out = capsys.readouterr().out
    assert "into runs/train/graspmf.pt" in out and "checkpoint written: runs/train/partial/graspmf.pt" in out


def test_an_explicit_out_is_written_where_it_says(spy, tmp_path):
    _large_set(tmp_path)
    target = tmp_path / "elsewhere" / "graspmf.pt"
    assert cli.main(["train", "graspmf", "--out", str(target)]) == 0
    assert spy[0].out == target


@pytest.mark.parametrize("page", ["README.md", "bench/data/README.md", "docs/adding-a-method.md"])
def test_the_docs_quote_the_build_time_constant(page):
    """The build time printed by `train` and `data build --help` is the one the docs quote."""
    text = (ROOT / page).read_text()
    quoted = set(re.findall(r"(\d+) min on 2 cores", text))
    assert str(LARGE_SET_BUILD_MINUTES) in quoted, f"{page} quotes {quoted}"
    assert quoted <= {str(LARGE_SET_BUILD_MINUTES), str(LARGE_SET_RESTORE_MINUTES)}, f"{page} quotes {quoted}"
