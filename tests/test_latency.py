"""`grasp-bench bench latency` on a plugin method: CSV columns, NFE, ratios against the bound."""

import pandas as pd

from grasp_bench.bench.cli import main
from grasp_bench.bench.contract import contract_observation
from grasp_bench.bench.latency import format_ratios, latency_frame, measure_methods


def test_measure_methods_times_each_budget_and_the_native_one(plugin_path):
    rows = measure_methods(["towards-centroid", "prior"], (1, 2), contract_observation(), warmup=1, repeats=3)
    frame = latency_frame(rows)
    assert set(zip(frame.method, frame["T"])) == {("towards-centroid", 1), ("towards-centroid", 2),
                                                  ("towards-centroid", 4), ("prior", 1), ("prior", 2)}
    assert frame.set_index(["method", "T"]).nfe[("towards-centroid", 4)] == 4
    lines = format_ratios(frame)
    assert any(line.startswith("towards-centroid: latency(T=4) / latency(T=1)") and "predicts" in line
               for line in lines)
    assert not any(line.startswith("prior: encoder") for line in lines)


def test_cli_writes_the_csv(plugin_path, tmp_path, capsys, monkeypatch):
    import grasp_bench.bench.cli.bench_cmd as bench_cmd
    from grasp_bench.bench import objects

    class _Obj:  # the dataset is replaced by the contract box: this test is about the command
        object_id, observation = "box", contract_observation()

    monkeypatch.setattr(objects, "load_bench_object", lambda *a, **k: _Obj())
    monkeypatch.setattr("grasp_bench.bench.data.load_manifest", lambda data: _Manifest())
    monkeypatch.setattr("grasp_bench.bench.data.read_grasp_file", lambda *a, **k: None)
    out = tmp_path / "lat.csv"
    assert main(["bench", "latency", "--methods", "towards-centroid", "--T", "1,2", "--repeats", "2",
                 "--out", str(out)]) == 0
    frame = pd.read_csv(out)
    assert list(frame.columns) == ["method", "T", "nfe", "latency_ms_median", "latency_ms_iqr"]
    assert frame["T"].tolist() == [1, 2, 4]
    assert "latency(T=2) / latency(T=1)" in capsys.readouterr().out
    assert bench_cmd.TARGETS["latency"].help


class _Manifest:
    mesh_root = "."

    def files(self, split):
        return ["box.h5"]
