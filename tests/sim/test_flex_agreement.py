"""Agreement with FleX labels over ACRONYM folders: sampling pools, tables, the CLI, and the
simulator's agreement on FleX objects it was not tuned on (docs/simulator.md)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from grasp_bench.bench.cli import main
from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.sim import SimConfig
from grasp_bench.bench.calibration.flex.agreement import (TUNING_PER_CLASS, agreement_table,
                                            load_labelled_objects, pooled_agreement,
                                            sample_indices, simulate_agreement,
                                            tuning_indices)

from .conftest import DATA, acronym_dir, acronym_dir_skip

FLEX_DATA = Path(__file__).resolve().parents[1] / "fixtures" / "acronym-flex"


def _labels(n_pos: int, n_neg: int) -> np.ndarray:
    return np.array([True] * n_pos + [False] * n_neg)


def test_holdout_and_tuning_pools_are_disjoint_and_cover_the_file():
    labels = _labels(300, 200)
    tuning, holdout = sample_indices(labels, None, "tuning"), sample_indices(labels, None, "holdout")
    assert list(tuning) == list(tuning_indices(labels))
    assert len(tuning) == 2 * TUNING_PER_CLASS and labels[tuning].sum() == TUNING_PER_CLASS
    assert not set(tuning) & set(holdout)
    assert sorted([*tuning, *holdout]) == list(range(len(labels)))


def test_stratified_draw_halves_and_tops_up_a_short_class():
    labels = _labels(300, 200)
    draw = sample_indices(labels, 40, "holdout", seed=3)
    assert len(draw) == 40 and labels[draw].sum() == 20
    assert not set(draw) & set(tuning_indices(labels))
    few_negatives = _labels(400, 30)  # 5 negatives left outside the tuning subset
    draw = sample_indices(few_negatives, 40, "holdout")
    assert len(draw) == 40 and (~few_negatives[draw]).sum() == 5
    uniform = sample_indices(labels, 40, "all", seed=3, stratify=False)
    assert len(uniform) == 40 and list(uniform) == sorted(uniform)
    with pytest.raises(GraspBenchError):
        sample_indices(labels, 10, "train")


def test_agreement_table_counts_per_group_and_pooled():
    trials = pd.DataFrame({
        "object": ["a", "a", "a", "b", "b"], "category": ["X", "X", "X", "Y", "Y"],
        "label": [1, 1, 0, 0, 1], "success": [1, 0, 0, 1, 1],
    })
    by_object = agreement_table(trials, "object").set_index("object")
    assert by_object.loc["a", ["tp", "fn", "fp", "tn", "n"]].tolist() == [1, 1, 0, 1, 3]
    assert by_object.loc["a", "balanced"] == pytest.approx(0.75)
    assert by_object.loc["b", "balanced"] == pytest.approx(0.5)
    pooled = pooled_agreement(trials)
    assert (pooled.tp, pooled.fn, pooled.fp, pooled.tn) == (2, 1, 1, 1)


def test_folder_without_grasp_files_is_a_clear_error(tmp_path):
    with pytest.raises(GraspBenchError, match="no grasps"):
        load_labelled_objects([tmp_path])


def test_evaluate_acronym_folder_prints_tables_and_pooled_agreement_last(tmp_path, capsys):
    out = tmp_path / "agreement"
    code = main(["evaluate", "--acronym", str(DATA), "--per-object", "4", "--workers", "1",
                 "--out", str(out)])
    assert code == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[-1].startswith("agreement: accuracy=") and " balanced=" in lines[-1]
    assert "per category:" in lines and "per object:" in lines
    with open(out / "trials.csv") as f:
        trials = list(csv.DictReader(f))
    assert len(trials) == 4 and sum(int(t["label"] == "True") for t in trials) == 2
    per_category = pd.read_csv(out / "per_category.csv")
    assert per_category["category"].tolist() == ["Mug"] and per_category["n"].tolist() == [4]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--acronym", "missing-folder"], "not a folder"),
        (["--acronym", str(DATA), "--per-object", "-1"], "--per-object"),
        (["--acronym", str(DATA), "--h5", "x.h5"], "--acronym alone"),
    ],
)
def test_evaluate_acronym_user_errors_are_one_line(argv, message, capsys):
    assert main(["evaluate", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


def test_unwritable_out_fails_before_simulating(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["evaluate", "--acronym", str(DATA), "--out", str(blocker / "sub")]) == 2
    assert "cannot write" in capsys.readouterr().err


# Measured at the calibrated defaults (docs/simulator.md); each threshold sits below the
# measurement by about the sampling spread of its draw. Naive replays score 0.46-0.64.
SHIPPED_PER_OBJECT = 12  # holdout grasps per shipped object, half positive: 48 trials, 0.854
MIN_BALANCED_SHIPPED = 0.75
MIN_BALANCED_ALL_20 = 0.80  # 100 holdout grasps per object measured 0.833
MIN_CATEGORY_ALL_20 = 0.65  # the worst category, Scissors, measured 0.715


def test_agreement_on_the_shipped_flex_objects():
    objects = load_labelled_objects([FLEX_DATA])
    assert sorted(o.category for o in objects) == ["Bottle", "Bowl", "Hat", "Knife"]
    indices = [sample_indices(o.data.labels, SHIPPED_PER_OBJECT, "holdout") for o in objects]
    trials = simulate_agreement(objects, indices, SimConfig(), workers=2)
    assert len(trials) == 4 * SHIPPED_PER_OBJECT
    assert pooled_agreement(trials).balanced_accuracy >= MIN_BALANCED_SHIPPED


@pytest.mark.slow
@acronym_dir_skip()
def test_agreement_on_all_20_flex_objects_outside_the_tuning_subset():
    objects = load_labelled_objects([acronym_dir(), DATA])
    assert len(objects) == 20, "the thresholds were measured on the 19 calibration objects + the Mug"
    indices = [sample_indices(o.data.labels, 50, "holdout") for o in objects]
    trials = simulate_agreement(objects, indices, SimConfig(), workers=2)
    assert pooled_agreement(trials).balanced_accuracy >= MIN_BALANCED_ALL_20
    assert agreement_table(trials, "category")["balanced"].min() >= MIN_CATEGORY_ALL_20
