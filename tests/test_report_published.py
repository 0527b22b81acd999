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


def _info(name, native, variant_of=None, budgets=()):
    return {name: {"native_T": native, "is_reference": False, "ignores_budget": False,
                   "report_budgets": list(budgets), "variant_of": variant_of}}  # fmt: skip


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
    # Each parent is repeated above its variants; a variant whose parent was not swept is left out.
    assert list(zip(variants.method, variants["T"])) == [("a", 1), ("a", 5), ("a-x", 1), ("a-x", 5), ("c", 20),
                                                         ("c-fit", 20)]  # fmt: skip
    assert variants_table(_budgets([("a", 5, 0.5)]), info).empty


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
              "device": "cpu", "data": None, "checkpoints": None, "out": "runs/published", "workers": 2}
    assert sweep_command(config) == ("grasp-bench sweep --methods graspmf,se3dif --T 1,5 --split id,real "
                                     "--grasps 100 --seeds 0,1 --out runs/published")
    config |= {"methods": None, "objects": 2, "orientation": "canonical", "observation": "partial"}
    assert sweep_command(config) == ("grasp-bench sweep --T 1,5 --split id,real --objects 2 --grasps 100 "
                                     "--seeds 0,1 --orientation canonical --observation partial --views 3 "
                                     "--out runs/published")


def test_the_sweep_command_plans_the_jobs_the_run_planned(tiny_data, tmp_path):
    """The replayed command, parsed by the real CLI, gives back the run's own sweep settings."""
    from grasp_bench.bench.cli import build_parser
    from grasp_bench.bench.cli.sweep_cmd import sweep_config
    from grasp_bench.bench.sweep import SweepConfig

    ran = SweepConfig(out=tmp_path / "run", methods=("oracle",), budgets=(1, 3), splits=("id",), grasps=4,
                      seeds=(0, 2), data=tiny_data, objects=1)  # fmt: skip
    args = build_parser().parse_args(sweep_command(ran.describe()).split()[1:])
    replayed = sweep_config(args)
    for name in ("methods", "budgets", "splits", "grasps", "seeds", "objects", "orientation", "observation",
                 "device", "out", "data"):
        assert getattr(replayed, name) == getattr(ran, name), name


def test_the_provenance_names_each_run_behind_a_current_job():
    config = {"methods": ["a"], "budgets": [1], "splits": ["id"], "grasps": 4, "seeds": [0], "out": "r",
              "orientation": "random"}
    runs = pd.DataFrame({"run_id": [1, 2, 3], "started": [0.0, 86400.0, 90000.0],
                         "config": [json.dumps(config)] * 3, "git_revision": ["abc123def4567890", None, "x"],
                         "versions": ['{"torch": "2.13.0"}'] * 3, "checkpoints": ['{"a": "0123456789abcdef"}'] * 3,
                         "sim_config": ['{"dt": 0.01}'] * 3})  # fmt: skip
    planned = pd.DataFrame({"run_id": [1, 1, 2], "job_key": ["k1", "k2", "k3"]})
    lines = provenance_lines(runs, planned)
    assert lines[0].startswith("- run 1, 1970-01-01 00:00 UTC, revision `abc123def456`, 2 current jobs: "
                               "`grasp-bench sweep --methods a --T 1 --split id --grasps 4 --seeds 0 --out r`")
    assert "`a` 0123456789ab" in lines[1]
    assert lines[2].startswith("- run 2, 1970-01-02") and "revision `unknown`" in lines[2]
    assert not any("run 3" in line for line in lines)  # it planned none of the current jobs
    assert lines[-1] == "- versions: torch 2.13.0"
    assert provenance_lines(runs.iloc[:0], planned) == ["(no runs)"]


def test_report_out_must_not_be_the_run_folder(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "results.sqlite").write_bytes(b"")
    for out in (run, tmp_path):
        done = subprocess.run([sys.executable, "-m", "grasp_bench.bench", "report", "--run", str(run), "--out", str(out)],
                              capture_output=True, text=True)  # fmt: skip
        assert done.returncode != 0 and "would replace the run folder" in done.stderr
        assert (run / "results.sqlite").exists()


@pytest.mark.parametrize("table", ["main", "ablation"])
def test_every_paper_row_names_a_registered_method(table):
    from grasp_bench.bench import registry

    assert {r.method for r in PAPER_ROWS if r.table == table} <= set(registry.names())
