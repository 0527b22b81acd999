"""`grasp-bench bench latency` on a plugin method: CSV columns, NFE, ratios against the bound."""

import re

import pandas as pd
import pytest

from grasp_bench.bench.cli import main
from grasp_bench.bench.testing.contract import contract_observation
from grasp_bench.bench.runner.latency import CSV_COLUMNS, format_ratios, format_shares, latency_frame, measure_methods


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
    assert (frame.torch_threads == 1).all() and frame.other_load.notna().all()
    row = frame.set_index(["method", "T"]).loc[("towards-centroid", 4)]
    assert row.encoder_share == row.encoder_ms / (row.encoder_ms + row.sample_ms)
    shares = format_shares(frame)
    assert len(shares) == 3 and all(line.startswith("towards-centroid T=") and "% of it" in line for line in shares)


def test_every_timing_runs_on_the_pinned_thread_count(plugin_path, monkeypatch):
    import torch

    from grasp_bench.bench.runner import metrics

    seen, real = [], metrics.measure_latency

    def spy(fn, **kwargs):
        return real(lambda: (seen.append(torch.get_num_threads()), fn()), **kwargs)

    monkeypatch.setattr(metrics, "measure_latency", spy)
    before = torch.get_num_threads()
    rows = measure_methods(["towards-centroid"], (1,), contract_observation(), warmup=1, repeats=2, threads=1)
    # encoder once, then for T in {1, 4} the sampling alone and the whole call; 1 + 2 calls each
    assert len(seen) == 3 * (1 + 2 * 2) and set(seen) == {1}
    assert {r.torch_threads for r in rows} == {1} and torch.get_num_threads() == before


def test_cli_writes_the_csv(plugin_path, tmp_path, capsys, monkeypatch, fake_load, contract_box_as_dataset):
    import grasp_bench.bench.cli.bench_cmd as bench_cmd

    from grasp_bench.bench.runner import metrics
    from grasp_bench.bench.runner.machine_load import LoadMonitor

    out = tmp_path / "lat.csv"
    assert main(["bench", "latency", "--methods", "towards-centroid", "--T", "1,2", "--repeats", "2",
                 "--out", str(out)]) == 0
    frame = pd.read_csv(out)
    assert list(frame.columns) == CSV_COLUMNS and CSV_COLUMNS[:5] == ["method", "T", "nfe", "latency_ms_median",
                                                                      "latency_ms_iqr"]
    assert frame["T"].tolist() == [1, 2, 4] and (frame.torch_threads == 1).all()
    printed = capsys.readouterr()
    assert "latency(T=2) / latency(T=1)" in printed.out and "towards-centroid T=1: encoder" in printed.out
    assert bench_cmd.TARGETS["latency"].help
    # On a busy machine (injected reading): one warning line, and the rows say so.
    # A look long enough that a few ms of descheduling on a loaded machine (the suite runs one
    # test process per core) barely move the injected 1.9 cores.
    monkeypatch.setattr(metrics, "LoadMonitor", lambda: LoadMonitor(pre_look_s=0.2, read_stat=fake_load(1.9)))
    assert main(["bench", "latency", "--methods", "towards-centroid", "--T", "1", "--repeats", "1",
                 "--latency-threads", "1", "--out", str(out)]) == 0
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("warning: the machine is busy (other processes' load ")
    assert 1.7 <= float(re.search(r"load (\d+\.\d) on", err[0]).group(1)) <= 2.2, err[0]
    assert pd.read_csv(out).busy.all()
    assert main(["bench", "latency", "--latency-threads", "0"]) == 2
    assert main(["bench", "latency", "--against", "graspmf"]) == 2
    # Against a call the run timed: every latency over that one, and the CPU named.
    monkeypatch.setattr(metrics, "LoadMonitor", LoadMonitor)
    assert main(["bench", "latency", "--methods", "towards-centroid", "--T", "1", "--repeats", "1",
                 "--against", "towards-centroid:4", "--out", str(out)]) == 0
    frame = pd.read_csv(out).set_index("T")
    assert list(frame.columns)[-1] == "x_against" and frame.x_against[4] == 1.0
    assert frame.x_against[1] == round(frame.latency_ms_median[1] / frame.latency_ms_median[4], 3)
    printed = capsys.readouterr().out
    assert "x_against: latency / latency(towards-centroid T=4)" in printed and " cores), torch pinned" in printed


def test_the_bound_counts_network_evaluations_not_steps():
    """A sampler with a fixed 50 evaluations on top of 2 per step (`se3dif-fit`): the bound from
    its T = 1 call (52 NFE) predicts its T = 70 call (190 NFE), not 70 times its T = 1 sampling."""
    frame = pd.DataFrame([
        dict(method="fit", T=1, nfe=52, latency_ms_median=62.0, encoder_ms=10.0, sample_ms=52.0),
        dict(method="fit", T=70, nfe=190, latency_ms_median=200.0, encoder_ms=10.0, sample_ms=190.0),
    ], columns=CSV_COLUMNS)  # fmt: skip
    lines = format_ratios(frame)
    assert lines[0] == "fit: encoder 10.00 ms, one network evaluation ~1.00 ms (from T=1, 52 NFE)"
    assert lines[1] == "fit: latency(T=70) / latency(T=1) = 3.23 (encoder + NFE evaluations predicts 3.23)"


def test_against_reads_method_and_budget():
    from grasp_bench.bench.runner.latency import against_column, parse_against

    assert parse_against("graspmf:5") == ("graspmf", 5)
    assert parse_against("my:method:2") == ("my:method", 2)
    for bad in ("graspmf", "graspmf:", ":5", "graspmf:0", "graspmf:x"):
        with pytest.raises(ValueError, match="METHOD:T"):
            parse_against(bad)
    frame = pd.DataFrame({"method": ["a", "a", "b"], "T": [1, 5, 1], "latency_ms_median": [10.0, 20.0, 40.0]})
    assert against_column(frame, "a", 5).tolist() == [0.5, 1.0, 2.0]
    assert against_column(frame, "a", 2) is None


def test_filtered_timings_put_the_filter_beside_the_draw_it_filters(plugin_path):
    from grasp_bench.bench.runner.filter_latency import FILTER_CSV_COLUMNS, filter_latency_frame, measure_filtered
    from grasp_bench.sim.cloud_filter import CloudFilter

    observation = contract_observation()
    check = CloudFilter()
    frame = filter_latency_frame(measure_filtered(["towards-centroid"], (1,), observation, check, "cloud", 3,
                                                  grasps=4, warmup=1, repeats=2))
    assert list(frame.columns) == FILTER_CSV_COLUMNS
    assert frame.method.tolist() == ["towards-centroid+cloud"] * 2 and frame["T"].tolist() == [1, 4]
    row = frame.set_index("T").loc[4]
    assert (row.oversample, row.drawn, row.nfe) == (3, 12, 3 * 4)
    assert row.x_draw == row.filter_ms / row.draw_ms and row.filter_share == row.filter_ms / row.latency_ms_median
    assert 0 <= row.kept <= 12
    assert row.torch_threads == 1 and row.filter_ms > 0


def test_cli_times_the_filtered_calls_against_the_raw_one(plugin_path, tmp_path, capsys, contract_box_as_dataset):
    out = tmp_path / "lat.csv"
    assert main(["bench", "latency", "--methods", "towards-centroid", "--T", "1", "--repeats", "1", "--grasps", "4",
                 "--filter", "cloud", "--oversample", "2", "--against", "towards-centroid:4", "--out", str(out)]) == 0
    raw, filtered = pd.read_csv(out).set_index("T"), pd.read_csv(tmp_path / "lat.filter.csv").set_index("T")
    assert filtered.method.unique().tolist() == ["towards-centroid+cloud"] and filtered.drawn.eq(8).all()
    assert filtered.x_against[4] == round(filtered.latency_ms_median[4] / raw.latency_ms_median[4], 3)
    printed = capsys.readouterr().out
    assert "through the cloud filter (K = 2: 8 grasps drawn per call" in printed
    assert "towards-centroid+cloud T=4: drawing 8 grasps" in printed and "% of the draw" in printed
    # Against a call this run did not time unfiltered (a filtered row's name): said, never divided by.
    assert main(["bench", "latency", "--methods", "towards-centroid", "--T", "1", "--repeats", "1", "--grasps", "4",
                 "--filter", "cloud", "--oversample", "2", "--against", "towards-centroid+cloud:4", "--out", str(out)]) == 0
    assert "x_against" not in pd.read_csv(tmp_path / "lat.filter.csv").columns
    assert "x_against left out: towards-centroid+cloud T=4 was not timed unfiltered" in capsys.readouterr().out


@pytest.mark.parametrize("argv, message", [
    (["--filter", "clod"], "unknown filter 'clod'. Did you mean 'cloud'?"),
    (["--filter", "cloud", "--oversample", "0"], "--oversample must be an integer >= 1, got 0"),
    (["--filter", "cloud", "--oversample", "200"],
     "--oversample 200 x --grasps 100 = 20000 grasps drawn, more than one call may draw (10000)"),
    (["--filter", "cloud", "--numerics-cost"], "--numerics-cost is a run of its own"),
])
def test_bad_filter_timings_are_refused_before_any_timing(argv, message, capsys):
    assert main(["bench", "latency", *argv]) == 2
    assert message in capsys.readouterr().err
