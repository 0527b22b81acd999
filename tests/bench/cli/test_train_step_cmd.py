"""`grasp-bench bench train-step`: a step's time split by phase, and its arithmetic, for a method."""

from __future__ import annotations

import csv
from pathlib import Path

from grasp_bench.bench import cli
from grasp_bench.methods.common.step_profile import PHASES, phase_column


def test_a_step_is_split_into_its_phases_and_set_against_its_arithmetic(tmp_path: Path, capsys) -> None:
    out = tmp_path / "steps.csv"
    assert cli.main(["bench", "train-step", "vsigd", "--steps", "3", "--warmup", "1", "--arithmetic",
                     "--out", str(out)]) == 0  # fmt: skip
    printed = capsys.readouterr().out
    assert "1 torch thread(s), native kernels" in printed and printed.count("\nvsigd ") == 1
    (row,) = list(csv.DictReader(out.open()))
    assert row["method"] == "vsigd" and row["threads"] == "1"
    phases = {p: float(row[phase_column(p)]) for p in PHASES}
    step = float(row["step_ms"])
    for phase in ("data", "encoder", "head", "backward", "optimiser"):
        assert 0 < phases[phase] < step, phase
    assert phases["head (no grad)"] == 0  # VSIGD's loss makes no targets with the network
    # Medians of the phases need not add up to the median step, but nothing large is unaccounted for.
    assert 0.7 * step < sum(phases.values()) < 1.3 * step
    assert int(row["macs"]) > 0 and float(row["bare_matmul_ms"]) > 0
