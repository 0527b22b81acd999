"""Calibrate `SimConfig` jointly on FleX-labelled ACRONYM objects by coordinate descent.

    python -m grasp_bench.bench.calibration.flex.calibrate --acronym DIR [DIR ...] [--passes 1] [--log FILE]

Every setting is scored on the tuning subsets of all objects at once
(`bench.calibration.flex.agreement`: `TUNING_PER_CLASS` positives and negatives per object), so
a change is kept only when it helps the pooled figure, not one object. The objective is the
pooled balanced accuracy minus a penalty for the worst category falling below
`--category-floor`. The chosen setting is then scored on the holdout grasps (never used for
tuning). One JSON line per setting goes to stdout and --log.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from grasp_bench.sim.config import SimConfig
from grasp_bench.bench.calibration.flex.agreement import (agreement_table, load_labelled_objects,
                                            pooled_agreement, sample_indices, simulate_agreement)

# Candidate values per parameter, searched one parameter at a time (current value kept on ties).
SEARCH_SPACE: dict[str, list[object]] = {
    "rotation_shake_amplitude": [0.5, 0.65, 0.8],
    "rotation_shake_pivot_z": [0.0, 0.1],
    "rotation_shake_frequency": [1.5, 2.0, 3.0],
    "spinning_friction": [0.005, 0.01, 0.02],
    "finger_friction": [0.25, 0.3, 0.4],
    "finger_force_per_kg": [100.0, 150.0, 250.0],
    "simulated_mass": [0.02, 0.05, 0.1],
    "grip_gyration_radius": [None, 0.06, 0.1],
    "linear_shake_frequency": [2.0, 4.0],
}
_MIN_GAIN = 0.003  # a change must beat the current objective by this much to be kept


def score(objects, pool: str, config: SimConfig, workers: int | None,
          category_floor: float, per_object: int | None = None) -> dict[str, object]:
    """Agreement of `config` on one pool of every object, as a JSON-able record."""
    indices = [sample_indices(o.data.labels, per_object, pool) for o in objects]
    start = time.perf_counter()
    trials = simulate_agreement(objects, indices, config, workers)
    seconds = time.perf_counter() - start
    pooled = pooled_agreement(trials)
    categories = agreement_table(trials, "category").set_index("category")["balanced"]
    shortfall = max(0.0, category_floor - float(categories.min()))
    return {"pool": pool, "balanced": pooled.balanced_accuracy, "tpr": pooled.tpr,
            "tnr": pooled.tnr, "worst_category": float(categories.min()),
            "objective": pooled.balanced_accuracy - shortfall,
            "categories": {k: round(float(v), 4) for k, v in categories.items()},
            "n": pooled.n, "trials_per_s": len(trials) / seconds}


def _log(record: dict, log_path: Path | None) -> None:
    line = json.dumps(record)
    print(line, flush=True)
    if log_path:
        with open(log_path, "a") as f:
            f.write(line + "\n")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--acronym", type=Path, nargs="+", required=True, metavar="DIR")
    parser.add_argument("--passes", type=int, default=1, help="sweeps over SEARCH_SPACE")
    parser.add_argument("--category-floor", type=float, default=0.80)
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--log", type=Path, default=None)
    parser.add_argument("--skip-search", action="store_true", help="only score the defaults")
    args = parser.parse_args(argv)

    objects = load_labelled_objects(args.acronym)
    best = SimConfig()
    best_score = score(objects, "tuning", best, args.workers, args.category_floor)
    _log({"stage": "tune", "changes": {}, **best_score}, args.log)
    for _ in range(0 if args.skip_search else args.passes):
        for name, values in SEARCH_SPACE.items():
            for value in values:
                if getattr(best, name) == value:
                    continue
                trial = best.replace(**{name: value})
                result = score(objects, "tuning", trial, args.workers, args.category_floor)
                _log({"stage": "tune", "changes": {name: value}, **result}, args.log)
                if result["objective"] > best_score["objective"] + _MIN_GAIN:
                    best, best_score = trial, result
    holdout = score(objects, "holdout", best, args.workers, args.category_floor, per_object=100)
    _log({"stage": "confirm", "fingerprint": best.fingerprint(), "config": best.to_dict(),
          "tuning": best_score, "holdout": holdout}, args.log)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
