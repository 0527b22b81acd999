"""What a published report needs beyond the main table: a store filled by several sweeps, the
variants' table, the paper's numbers beside this store's, and the commands behind them."""

import json
import subprocess
import sys

import pandas as pd
import pytest

from grasp_bench.reports.paper_results import PAPER_ROWS, paper_table
from grasp_bench.reports.provenance import provenance_lines, sweep_command
from grasp_bench.reports.summary import store_method_info
from grasp_bench.reports.tables import main_table, table_splits, variants_table


def _budgets(rows, splits=("id", "ood")):
    return pd.DataFrame([{"method": m, "T": T, "split": s, "sr_mean": sr, "sr_std": 0.1, "emd_mean": 0.5,
                          "emd_std": 0.1, "nfe": T, "latency_ms": 10.0 * T}
                         for m, T, sr in rows for s in splits])  # fmt: skip


def _info(name, native, variant_of=None, budgets=(), main_row=None):
    info = {"native_T": native, "is_reference": False, "ignores_budget": False,
            "report_budgets": list(budgets), "variant_of": variant_of}
    return {name: info | ({} if main_row is None else {"main_row": main_row})}


def test_the_method_info_of_every_run_is_kept_and_the_latest_wins():
    runs = pd.DataFrame({"run_id": [2, 1, 3], "config": [
        json.dumps({"method_info": _info("a", 5) | _info("b", 1)}),
        json.dumps({"method_info": _info("a", 1)}),
        json.dumps({"method_info": _info("a-x", 5, variant_of="a")}),
    ]})  # fmt: skip
    info = store_method_info(runs)
    assert set(info) == {"a", "b", "a-x"}
    assert info["a"]["native_T"] == 5  # run 2 comes after run 1, whatever the frame's order
    assert store_method_info(pd.DataFrame(columns=["run_id", "config"])) == {}


def test_variants_leave_the_main_table_for_a_table_of_their_family():
    budgets = _budgets([("a", 1, 0.3), ("a", 5, 0.5), ("a-x", 1, 0.2), ("a-x", 5, 0.4), ("c", 20, 0.6),
                        ("c-fit", 20, 0.7), ("lonely-v", 3, 0.1)], splits=("id", "ood", "real"))
    info = (_info("a", 5, budgets=(1, 5)) | _info("a-x", 5, "a", (1, 5)) | _info("c", 20)
            | _info("c-fit", 20, "c") | _info("lonely-v", 3, "not-swept"))  # fmt: skip
    main = main_table(budgets, info)
    assert list(zip(main.method, main["T"])) == [("a", 1), ("a", 5), ("c", 20)]
    assert "SR REAL (%)" in main and main["SR REAL (%)"].iloc[0] == "30.0 ± 10.0"
    variants = variants_table(budgets, info)
    # Each parent leads its variants; a variant whose parent was not swept still has its rows.
    assert list(zip(variants.method, variants["T"])) == [("a", 1), ("a", 5), ("a-x", 1), ("a-x", 5), ("c", 20),
                                                         ("c-fit", 20), ("lonely-v", 3)]  # fmt: skip
    assert variants_table(_budgets([("a", 5, 0.5)]), info).empty
    only_variants = _budgets([("a-x", 5, 0.4)])
    assert main_table(only_variants, info).empty and variants_table(only_variants, info).method.tolist() == ["a-x"]


def test_a_main_row_variant_sits_beside_its_method_and_leaves_the_variants_table():
    budgets = _budgets([("c", 20, 0.6), ("c-fit", 20, 0.7), ("c-x", 20, 0.5)])
    info = _info("c", 20) | _info("c-fit", 20, "c", main_row=True) | _info("c-x", 20, "c", main_row=False)
    assert list(zip(main_table(budgets, info).method, main_table(budgets, info)["T"])) == [("c", 20), ("c-fit", 20)]
    assert variants_table(budgets, info).method.tolist() == ["c", "c-x"]
    # A store swept before `main_row` was recorded keeps every variant in the variants' table.
    older = _info("c", 20) | _info("c-fit", 20, "c") | _info("c-x", 20, "c")
    assert main_table(budgets, older).method.tolist() == ["c"]
    assert variants_table(budgets, older).method.tolist() == ["c", "c-fit", "c-x"]


def test_table_splits_put_id_and_ood_first():
    assert table_splits(_budgets([("a", 1, 0.5)], splits=("real", "train", "id"))) == ["id", "ood", "real", "train"]
    assert table_splits(pd.DataFrame(columns=["split"])) == ["id", "ood"]


def test_the_paper_table_sets_the_published_rows_beside_the_stores():
    budgets = _budgets([("graspmf", 5, 0.345), ("graspmf", 1, 0.2), ("se3dif", 70, 0.44), ("graspmf-gs", 5, 0.4),
                        ("bridger", 5, 0.3)])  # fmt: skip
    main = paper_table(budgets, "main")
    assert list(zip(main.method, main["T"])) == [("se3dif", 70), ("graspmf", 5), ("graspmf", 1)]  # bridger T=40 not swept
    row = main[(main.method == "graspmf") & (main["T"] == 5)].iloc[0]
    published = next(r for r in PAPER_ROWS if (r.method, r.T, r.table) == ("graspmf", 5, "main"))
    assert row["paper SR ID (%)"] == published.sr_id and row["SR ID (%)"] == 34.5
    assert row["paper NFE"] == 5 and row["NFE"] == 5 and row["latency ms (here)"] == 50.0
    ablation = paper_table(budgets, "ablation")
    assert ablation.method.tolist() == ["graspmf", "graspmf-gs"] and "paper NFE" not in ablation
    assert paper_table(_budgets([("other", 1, 0.5)])).empty


def test_the_sweep_command_replays_the_run_config():
    config = {"methods": ["graspmf", "se3dif"], "budgets": [1, 5], "splits": ["id", "real"], "objects": None,
              "grasps": 100, "seeds": [0, 1], "orientation": "random", "observation": "full", "views": 3,
              "device": "cpu", "data": None, "checkpoints": None, "out": "runs/published", "workers": 2,
              "latency_repeats": 5, "latency_threads": 1}
    assert sweep_command(config) == ("grasp-bench sweep --methods graspmf,se3dif --T 1,5 --split id,real "
                                     "--grasps 100 --seeds 0,1 --out runs/published --latency-repeats 5 "
                                     "--latency-threads 1")
    # No --methods given: the methods the run resolved; paths are quoted for the shell.
    config |= {"methods": None, "method_info": {"oracle": {}, "prior": {}}, "objects": 2,
               "orientation": "canonical", "observation": "partial", "out": "my runs/x"}
    assert sweep_command(config) == ("grasp-bench sweep --methods oracle,prior --T 1,5 --split id,real --objects 2 "
                                     "--grasps 100 --seeds 0,1 --orientation canonical --observation partial "
                                     "--views 3 --out 'my runs/x' --latency-repeats 5 --latency-threads 1")


@pytest.mark.parametrize("settings", [
    dict(methods=("oracle",), objects=1, seeds=(0, 2)),
    dict(methods=None, orientation="canonical", latency_repeats=2, latency_threads=2),
    dict(methods=("prior",), observation="partial", views=2, out_name="a run"),
    dict(methods=None, filters=("none", "cloud"), oversample=3, filter_margin=0.0023, filter_min_points=2),
])  # fmt: skip
def test_the_sweep_command_plans_the_jobs_the_run_planned(tiny_data, tmp_path, settings):
    """The replayed command, parsed by the real CLI, plans the very jobs (same keys) the run did."""
    import shlex

    from grasp_bench.bench.core import registry
    from grasp_bench.bench.cli import build_parser
    from grasp_bench.bench.cli.sweep_cmd import sweep_config
    from grasp_bench.bench.runner.plan import SweepConfig, planned_jobs

    settings = dict(settings)
    out = tmp_path / settings.pop("out_name", "run")
    ran = SweepConfig(out=out, budgets=(1, 3), splits=("id",), grasps=4, data=tiny_data, **settings)
    described = ran.describe()
    if ran.methods is None:  # what the sweep records beside its arguments: the methods it resolved
        described["method_info"] = {entry.name: {} for entry, _, _ in registry.runnable(None)[0]}
        described["method_info"] |= {f"{m}+{f}": {"filter": f} for m in list(described["method_info"])
                                     for f in ran.filters if f != "none"}  # its filtered rows
    args = build_parser().parse_args(shlex.split(sweep_command(described))[1:])
    replayed = sweep_config(args)
    assert [j.key for j in planned_jobs(replayed)] == [j.key for j in planned_jobs(ran)]
    assert (replayed.latency_repeats, replayed.latency_threads) == (ran.latency_repeats, ran.latency_threads)


def test_the_provenance_names_the_run_that_computed_each_job():
    config = {"methods": ["a"], "budgets": [1], "splits": ["id"], "grasps": 4, "seeds": [0], "out": "r",
              "orientation": "random"}
    runs = pd.DataFrame({"run_id": [1, 2, 3, 4], "started": [0.0, 86400.0, 90000.0, 95000.0],
                         "config": [json.dumps(config)] * 4,
                         "git_revision": ["abc123def4567890", None, "x", "newer0000000"],
                         "versions": ['{"torch": "2.13.0"}'] * 4,
                         "checkpoints": ['{"a": "0123456789abcdef"}', "null", "{}", "{}"],
                         "sim_config": ['{"dt": 0.01}'] * 4})  # fmt: skip
    # Run 4 (a newer revision) planned every job again and found k1, k2 done by run 1, k3 by run 2.
    planned = pd.DataFrame({"run_id": [4, 4, 4, 4], "job_key": ["k1", "k2", "k3", "k4"]})
    jobs = pd.DataFrame({"run_id": [1, 1, 2], "job_key": ["k1", "k2", "k3"], "status": ["done"] * 3})
    lines = provenance_lines(runs, planned, jobs)
    assert lines[0].startswith("- run 1, 1970-01-01 00:00 UTC, revision `abc123def456`, 2 current jobs computed: "
                               "`grasp-bench sweep --methods a --T 1 --split id --grasps 4 --seeds 0 --out r`")
    assert "`a` 0123456789ab" in lines[1]
    assert lines[2].startswith("- run 2, 1970-01-02") and "revision `unknown`, 1 current jobs computed:" in lines[2]
    assert "checkpoints (sha256): -" in lines[3]  # a null column reads as none
    assert lines[4].startswith("- run 4,") and "0 current jobs computed, 1 planned without a result yet" in lines[4]
    assert not any("run 3" in line for line in lines)  # it computed and awaits none of the current jobs
    assert lines[-1] == "- versions: torch 2.13.0"
    assert provenance_lines(runs.iloc[:0], planned, jobs) == ["(no runs)"]


def test_report_out_must_not_replace_what_is_not_a_report(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "results.sqlite").write_bytes(b"")
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "keep.txt").write_text("mine")
    refusals = {run: "would replace the run folder", tmp_path: "would replace the run folder",
                run / "results.sqlite": "is a file", tmp_path / "notes": "holds files that are not a report"}
    for out, message in refusals.items():
        done = subprocess.run([sys.executable, "-m", "grasp_bench.bench", "report", "--run", str(run), "--out", str(out)],
                              capture_output=True, text=True)  # fmt: skip
        assert done.returncode != 0 and message in done.stderr, (out, done.stderr)
    assert (run / "results.sqlite").exists() and (tmp_path / "notes" / "keep.txt").read_text() == "mine"


@pytest.mark.parametrize("table", ["main", "ablation"])
def test_every_paper_row_names_a_registered_method(table):
    from grasp_bench.bench.core import registry

    assert {r.method for r in PAPER_ROWS if r.table == table} <= set(registry.names())
