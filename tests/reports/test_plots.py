"""The budget and Pareto figures: each method's budgets joined (raw solid, filtered dashed, in its
method's colour) and T labels that do not sit on top of each other."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

from grasp_bench.reports import plots  # noqa: E402


def _budgets() -> pd.DataFrame:
    rows = []
    for method, shift in (("graspmf", 0.0), ("graspmf+cloud", 0.1), ("se3dif", 0.02)):
        for i, T in enumerate((1, 2, 5, 10)):  # a cluster: latencies within 12 % of each other
            rows.append({"method": method, "T": T, "split": "id", "latency_ms": 40 + 1.5 * i + 3 * shift,
                         "sr_mean": 0.3 + 0.01 * i + shift, "sr_ci_low": 0.2, "sr_ci_high": 0.5})
    for latency, sr in ((0.1, 1.0), (3000.0, 0.0)):  # the bounds that stretch the axes, as oracle and prior do
        rows.append({"method": f"bound{latency}", "T": 1, "split": "id", "latency_ms": latency, "sr_mean": sr,
                     "sr_ci_low": sr, "sr_ci_high": sr})
    return pd.DataFrame(rows)


def test_a_method_and_its_filtered_row_share_a_colour_and_differ_in_line_style():
    colours = plots._colors(["graspmf", "graspmf+cloud", "se3dif"])
    assert colours["graspmf"] == colours["graspmf+cloud"] != colours["se3dif"]
    assert (plots._line_style("graspmf"), plots._line_style("graspmf+cloud")) == ("-", "--")


def test_clustered_t_labels_of_the_pareto_plot_do_not_overlap(tmp_path, monkeypatch):
    figures = []
    monkeypatch.setattr(plt, "close", figures.append)  # keep the figure to measure its labels
    plots.pareto_plot(_budgets(), tmp_path / "pareto.png")
    (ax,) = figures[0].axes
    renderer = figures[0].canvas.get_renderer()
    boxes = [t.get_window_extent(renderer) for t in ax.texts]
    assert len(boxes) == 14
    assert not [(i, j) for i in range(14) for j in range(i) if boxes[i].overlaps(boxes[j])]
    styles = {line.get_label(): line.get_linestyle() for line in ax.get_lines()}
    assert styles["graspmf"] == "-" and styles["graspmf+cloud"] == "--"


def test_raw_and_filtered_rows_have_a_frontier_each_and_the_bounds_none(tmp_path, monkeypatch):
    figures = []
    monkeypatch.setattr(plt, "close", figures.append)
    budgets = _budgets()
    budgets = pd.concat([budgets, budgets[budgets.method == "bound0.1"].assign(method="bound0.1+cloud")])
    plots.pareto_plot(budgets, tmp_path / "pareto.png", references={"bound0.1", "bound3000.0"})
    (ax,) = figures[0].axes
    fronts = {line.get_label(): line for line in ax.get_lines() if line.get_label().startswith("Pareto")}
    assert set(fronts) == {"Pareto frontier (raw draws)", "Pareto frontier (filtered rows)"}
    assert fronts["Pareto frontier (filtered rows)"].get_linestyle() == "--"
    filtered_y = set(fronts["Pareto frontier (filtered rows)"].get_ydata())
    assert 100.0 not in filtered_y  # the filtered bound is still a bound, not on the frontier
    assert filtered_y <= {100 * v for v in budgets[budgets.method == "graspmf+cloud"].sr_mean}
