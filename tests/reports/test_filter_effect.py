"""The filter-effect table: each filtered row beside its raw row, with failure shares counted by hand."""

import numpy as np
import pandas as pd
import pytest

from grasp_bench.bench.runner.filtering import row_name, split_row
from grasp_bench.reports.filter_effect import filter_effect_table


def _trials(method: str, reasons: list[str]) -> pd.DataFrame:
    return pd.DataFrame({"method": method, "T": 5, "split": "id", "reason": reasons,
                         "success": [r == "success" for r in reasons]})


def _budget(method: str, sr: float, latency: float) -> dict:
    return {"method": method, "T": 5, "split": "id", "sr_mean": sr, "latency_ms": latency}


def test_each_filtered_row_is_read_beside_its_raw_row():
    raw = ["success"] * 2 + ["collision_at_start"] * 4 + ["nothing_between_fingers"] * 2 + ["dropped_during_lift"] * 2
    filtered = ["success"] * 6 + ["dropped_during_lift"] * 2 + ["filtered_out"] * 2
    trials = pd.concat([_trials("graspmf", raw), _trials("graspmf+cloud", filtered),
                        _trials("se3dif+cloud", ["success"] * 10)])  # no raw row: no line
    budgets = pd.DataFrame([_budget("graspmf", 0.2, 10.0), _budget("graspmf+cloud", 0.6, 45.0),
                            _budget("se3dif+cloud", 1.0, 5.0)])
    (line,) = filter_effect_table(budgets, trials).to_dict("records")
    assert (line["method"], line["filter"], line["T"], line["split"]) == ("graspmf", "cloud", 5, "id")
    assert (line["SR raw %"], line["SR filtered %"], line["gain (points)"]) == (20.0, 60.0, 40.0)
    assert line["filled %"] == 80.0  # 2 of 10 grasps had no survivor
    assert (line["collision at start, raw %"], line["collision + empty, raw %"]) == (50.0, 75.0)  # of 8 failures
    assert (line["collision at start, filtered %"], line["collision + empty, filtered %"]) == (0.0, 0.0)
    assert line["filtered out %"] == 50.0  # 2 of its 4 failures
    assert (line["latency raw (ms)"], line["latency filtered (ms)"], line["latency ratio"]) == (10.0, 45.0, 4.5)


def test_a_row_without_failures_has_no_failure_shares():
    trials = pd.concat([_trials("prior", ["collision_at_start"] * 3), _trials("prior+collision", ["success"] * 3)])
    budgets = pd.DataFrame([_budget("prior", 0.0, 1.0), _budget("prior+collision", 1.0, 2.0)])
    (line,) = filter_effect_table(budgets, trials).to_dict("records")
    assert line["collision at start, raw %"] == 100.0 and np.isnan(line["collision at start, filtered %"])


def test_without_filtered_rows_the_table_is_empty():
    trials = _trials("graspmf", ["success"])
    assert filter_effect_table(pd.DataFrame([_budget("graspmf", 1.0, 1.0)]), trials).empty


@pytest.mark.parametrize("method, name", [("graspmf", "none"), ("graspmf", "cloud"), ("graspmf@2500", "empty")])
def test_split_row_undoes_row_name(method, name):
    assert split_row(row_name(method, name)) == (method, None if name == "none" else name)
