"""Reports read what each sampler class declared (stored by the sweep), never method names."""

import pandas as pd

from grasp_bench.bench.core import registry
from grasp_bench.reports.summary import method_info, reference_methods
from grasp_bench.reports.tables import main_table


def _budgets(rows):
    return pd.DataFrame([{"method": m, "T": T, "split": s, "sr_mean": 0.5, "sr_std": 0.1, "emd_mean": 1.0,
                          "emd_std": 0.1} for m, T in rows for s in ("id", "ood")])  # fmt: skip


def test_main_table_rows_come_from_declared_budgets_and_reference_flags():
    budgets = _budgets([("zeta", 1), ("zeta", 2), ("zeta", 5), ("alpha", 1), ("alpha", 10), ("aaa-bound", 1)])
    info = {
        "zeta": {"native_T": 2, "is_reference": False, "report_budgets": [1, 5]},
        "alpha": {"native_T": 10, "is_reference": False, "report_budgets": []},
        "aaa-bound": {"native_T": 1, "is_reference": True, "report_budgets": []},
    }
    table = main_table(budgets, info)
    assert list(zip(table.method, table["T"])) == [("alpha", 10), ("zeta", 1), ("zeta", 2), ("zeta", 5),
                                                   ("aaa-bound", 1)]  # fmt: skip
    assert reference_methods(info) == {"aaa-bound"}


def test_method_info_reads_the_run_config_and_older_stores():
    assert method_info({"native_T": {"m": 3}}) == {"m": {"native_T": 3}}
    stored = {"native_T": {"m": 3}, "method_info": {"m": {"native_T": 3, "is_reference": True}}}
    assert reference_methods(method_info(stored)) == {"m"}


def test_builtin_metadata():
    info = {name: registry.load_class(name).report_info() for name in registry.names()}
    assert {m for m, i in info.items() if i["is_reference"]} == {"oracle", "prior"}
    assert {m for m, i in info.items() if i["ignores_budget"]} == {"antipodal", "oracle", "prior"}
    assert info["graspmf"]["report_budgets"] == [1, 5]
    # The public SE3Dif script's sampler is a main row for both score-based methods; every other
    # variant (ablations, diagnoses) keeps to the variants' table.
    assert {m for m, i in info.items() if i["main_row"]} == {"se3dif-fit", "vsigd-fit"}
    assert all(info[m]["variant_of"] for m in ("se3dif-fit", "vsigd-fit"))


def test_the_report_says_which_orientation_the_current_jobs_used():
    from grasp_bench.reports.report import orientation_line
    from grasp_bench.reports.summary import orientations

    runs = pd.DataFrame({"run_id": [1, 2], "config": ['{"grasps": 4}', '{"orientation": "random"}']})
    assert orientations(runs, pd.DataFrame({"run_id": [1, 1]})) == ["canonical"]  # before the option
    assert orientations(runs, pd.DataFrame({"run_id": [2]})) == ["random"]
    assert orientations(runs, pd.DataFrame({"run_id": [1, 2]})) == ["canonical", "random"]
    assert orientation_line(["random"]).startswith("Orientation: random (each object and seed")
    assert orientation_line(["canonical", "random"]).startswith("Orientation: mixed (canonical, random)")
    assert orientation_line([]) == "Orientation: - (no jobs)."


def test_the_main_table_carries_the_bootstrap_interval_of_each_success_rate():
    from grasp_bench.bench.core.success import summarize_success
    from grasp_bench.reports.summary import per_budget

    srs = [0.2, 0.4, 0.9, 1.0]
    objects = pd.DataFrame({"method": "m", "T": 1, "split": "id", "object": list("abcd"), "seeds": [3, 3, 3, 2],
                            "success_rate": srs,
                            "emd": 1.0, "emd_floor": 0.5, "latency_ms": 1.0, "latency_iqr_ms": 0.1, "nfe": 1,
                            "collision_rate": 0.0, "torch_threads": 1, "other_load": 0.0, "latency_busy": 0})
    budgets = per_budget(objects)
    expected = summarize_success(srs)
    row = budgets.iloc[0]
    assert (row.sr_ci_low, row.sr_ci_high) == (expected.ci_low, expected.ci_high)
    assert row.sr_ci_low < row.sr_mean < row.sr_ci_high
    table = main_table(budgets, {"m": {"native_T": 1}})
    assert table["SR ID 95% CI"].iloc[0] == f"[{100 * expected.ci_low:.1f}, {100 * expected.ci_high:.1f}]"
    assert table.seeds.iloc[0] == 2  # the fewest seeds of any object: "d" has 2, the others 3
    assert table["SR OOD 95% CI"].iloc[0] == "-"  # no ood rows
    # Per-budget rows without the interval (older callers) read "-" rather than failing.
    assert main_table(_budgets([("m", 1)]), {"m": {"native_T": 1}})["SR ID 95% CI"].iloc[0] == "-"
