"""Calibrate `SimConfig` against FleX labels by coordinate descent on balanced accuracy.

    python -m grasp_bench.sim.calibrate --h5 FILE --mesh-root DIR [--per-class 100]

Tunes on a fixed stratified subset, then confirms the chosen config on every grasp of the file.
Prints one JSON line per evaluated setting (also appended to --log).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from grasp_bench.sim.acronym_h5 import read_acronym_h5
from grasp_bench.sim.agreement import Agreement, stratified_subset
from grasp_bench.sim.config import SimConfig
from grasp_bench.sim.evaluate import evaluate_grasps

# Candidate values per parameter, searched one parameter at a time (current value kept on ties).
SEARCH_SPACE: dict[str, list[float]] = {
    "spinning_friction": [0.0, 0.003, 0.01, 0.02],
    "rotation_shake_amplitude": [0.5, 0.6, 0.65, 0.7, 0.8],
    "finger_force_per_kg": [75.0, 100.0, 150.0, 300.0],
    "finger_friction": [0.2, 0.25, 0.3, 0.5],
    "linear_shake_amplitude": [0.03, 0.05, 0.08],
    "collision_margin": [0.0005, 0.001],
    "rotation_shake_pivot_z": [0.0, 0.1],
    "finger_mass": [0.02, 0.1],
}
_MIN_GAIN = 0.005  # a change must beat the current setting by this much to be kept


def _score(data, indices: np.ndarray, config: SimConfig, workers: int | None) -> tuple:
    start = time.perf_counter()
    verdicts = evaluate_grasps(data.obj, data.grasps[indices], config, workers=workers)
    seconds = time.perf_counter() - start
    predicted = np.array([v.success for v in verdicts])
    return Agreement.of(predicted, data.labels[indices]), len(indices) / seconds, predicted


def _log(record: dict, log_path: str | None) -> None:
    line = json.dumps(record)
    print(line, flush=True)
    if log_path:
        with open(log_path, "a") as f:
            f.write(line + "\n")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--h5", required=True)
    parser.add_argument("--mesh-root", required=True)
    parser.add_argument("--per-class", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--passes", type=int, default=1)
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--log", default=None)
    parser.add_argument("--skip-search", action="store_true", help="only confirm the defaults")
    args = parser.parse_args(argv)

    data = read_acronym_h5(args.h5, args.mesh_root)
    if data.labels is None:
        parser.error("the file has no FleX labels")
    subset = stratified_subset(data.labels, args.per_class, args.seed)
    best = SimConfig()
    best_score, rate, _ = _score(data, subset, best, args.workers)
    _log({"stage": "tune", "changes": {}, "balanced": best_score.balanced_accuracy,
          "trials_per_s": rate}, args.log)
    for _ in range(0 if args.skip_search else args.passes):
        for name, values in SEARCH_SPACE.items():
            for value in values:
                if getattr(best, name) == value:
                    continue
                trial = best.replace(**{name: value})
                score, rate, _ = _score(data, subset, trial, args.workers)
                _log({"stage": "tune", "changes": {name: value},
                      "balanced": score.balanced_accuracy, "trials_per_s": rate}, args.log)
                if score.balanced_accuracy > best_score.balanced_accuracy + _MIN_GAIN:
                    best, best_score = trial, score
    everything = np.arange(len(data.grasps))
    full, rate, predicted = _score(data, everything, best, args.workers)
    outside = np.setdiff1d(everything, subset)
    held_out = Agreement.of(predicted[outside], data.labels[outside])
    _log({"stage": "confirm", "config": best.to_dict(), "fingerprint": best.fingerprint(),
          "subset_balanced": best_score.balanced_accuracy, "tp": full.tp, "fn": full.fn,
          "fp": full.fp, "tn": full.tn, "accuracy": full.accuracy,
          "balanced": full.balanced_accuracy, "trials_per_s": rate,
          "outside_subset_balanced": held_out.balanced_accuracy}, args.log)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
