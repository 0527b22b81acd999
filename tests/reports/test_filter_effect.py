"""The filter-effect table: each filtered row beside its raw row, on the jobs both have, with
failure shares counted by hand."""

import numpy as np
import pandas as pd
import pytest

from grasp_bench.bench.runner.filtering import row_name, split_row
from grasp_bench.reports.filter_effect import filter_effect_table


def _trials(method: str, reasons: list[str], obj: str = "a", seed: int = 0) -> pd.DataFrame:
    return pd.DataFrame({"method": method, "T": 5, "split": "id", "object": obj, "seed": seed, "reason": reasons,
                         "success": [r == "success" for r in reasons]})


def _budget(method: str, latency: float) -> dict:
    return {"method": method, "T": 5, "split": "id", "latency_ms": latency}


def test_each_filtered_row_is_read_beside_its_raw_row():
    raw = ["success"] * 2 + ["collision_at_start"] * 4 + ["nothing_between_fingers"] * 2 + ["dropped_during_lift"] * 2
    filtered = ["success"] * 6 + ["dropped_during_lift"] * 2 + ["filtered_out"] * 2
    trials = pd.concat([_trials("graspmf", raw), _trials("graspmf+cloud", filtered),
                        _trials("se3dif+cloud", ["success"] * 10)])  # no raw row: no line
    budgets = pd.DataFrame([_budget("graspmf", 10.0), _budget("graspmf+cloud", 45.0), _budget("se3dif+cloud", 5.0)])
    (line,) = filter_effect_table(budgets, trials).to_dict("records")
    assert (line["method"], line["filter"], line["T"], line["split"]) == ("graspmf", "cloud", 5, "id")
    assert (line["objects"], line["jobs"]) == (1, 1)
    assert (line["SR raw %"], line["SR filtered %"], line["gain (points)"]) == (20.0, 60.0, 40.0)
    assert line["filled %"] == 80.0  # 2 of 10 grasps had no survivor
    assert line["collision at start, raw % of grasps"] == 40.0 and line["collision at start, filtered % of grasps"] == 0
    assert line["collision at start, raw % of failures"] == 50.0  # 4 of 8 failures
    assert line["collision + empty, raw % of failures"] == 75.0
    assert line["collision + empty, filtered % of failures"] == 0.0
    assert line["filtered out % of failures"] == 50.0  # 2 of its 4 failures
    assert (line["latency raw (ms)"], line["latency filtered (ms)"], line["latency ratio"]) == (10.0, 45.0, 4.5)


def test_the_rows_are_compared_on_the_jobs_both_have():
    trials = pd.concat([_trials("graspmf", ["success", "collision_at_start"], "a"),
                        _trials("graspmf", ["collision_at_start"] * 2, "b"),  # a job the filtered row lacks
                        _trials("graspmf", ["success"] * 2, "a", seed=1),
                        _trials("graspmf+cloud", ["success"] * 2, "a"), _trials("graspmf+cloud", ["success"] * 2, "c")])
    budgets = pd.DataFrame([_budget("graspmf", 1.0), _budget("graspmf+cloud", 2.0)])
    (line,) = filter_effect_table(budgets, trials).to_dict("records")
    assert (line["objects"], line["jobs"]) == (1, 1)  # object a, seed 0
    assert (line["SR raw %"], line["SR filtered %"]) == (50.0, 100.0)


def test_a_row_without_failures_has_no_failure_shares():
    trials = pd.concat([_trials("prior", ["collision_at_start"] * 3), _trials("prior+collision", ["success"] * 3)])
    budgets = pd.DataFrame([_budget("prior", 1.0), _budget("prior+collision", 2.0)])
    (line,) = filter_effect_table(budgets, trials).to_dict("records")
    assert line["collision at start, raw % of failures"] == 100.0
    assert np.isnan(line["collision at start, filtered % of failures"])
    assert line["collision at start, filtered % of grasps"] == 0.0


def test_without_filtered_rows_the_table_is_empty():
    assert filter_effect_table(pd.DataFrame([_budget("graspmf", 1.0)]), _trials("graspmf", ["success"])).empty


@pytest.mark.parametrize("method, name", [("graspmf", "none"), ("graspmf", "cloud"), ("graspmf@2500", "empty")])
def test_split_row_undoes_row_name(method, name):
    assert split_row(row_name(method, name)) == (method, None if name == "none" else name)
