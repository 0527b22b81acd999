"""The compute-curve figure: a row of panels per split, one line per method and T in each, the
kept steps ticked by name."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

from grasp_bench.reports import compute_curve  # noqa: E402


def test_each_split_has_its_panels_and_each_method_its_line(tmp_path, monkeypatch):
    rows = [{"method": m, "T": T, "split": split, "step": step, "core_hours": step / 2e4, "sr": 10.0,
             "sr_low": 5.0, "sr_high": 15.0}
            for m, T in (("graspmf", 1), ("graspmf", 5), ("se3dif", 70)) for split in ("ood", "id", "real")
            for step in (2500, 5000, 40000)]  # fmt: skip
    figures = []
    monkeypatch.setattr(plt, "close", figures.append)
    compute_curve.compute_plot(pd.DataFrame(rows), tmp_path / "curve.png")
    axes = figures[0].axes
    assert len(axes) == 6 and [ax.get_ylabel() for ax in axes[::2]] == ["SR on id (%)", "SR on ood (%)",
                                                                        "SR on real (%)"]
    assert all(len(ax.containers) == 3 for ax in axes)  # one error-bar line per (method, T)
    figures[0].canvas.draw()
    assert [t.get_text() for t in axes[0].get_xticklabels()] == ["2.5k", "5k", "40k"]
    assert compute_curve._step_label(1_870_000) == "1.87M" and compute_curve._step_label(40) == "40"
