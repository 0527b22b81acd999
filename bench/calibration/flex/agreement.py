"""Agreement of the simulator with FleX labels over folders of ACRONYM objects.

A folder in ACRONYM's layout holds `grasps/<Category>_<id>_<scale>.h5` and the meshes that each
file's `object/file` names, relative to the folder. For each object this module samples grasps
from one of three pools, simulates them all in one worker pool, and tabulates the confusion
counts per object, per category and pooled.

Pools: the *tuning* subset is a fixed stratified draw (`TUNING_PER_CLASS` positives and as many
negatives per object, seed `TUNING_SEED`) that `bench.calibration.flex.calibrate` tunes on;
*holdout* is every other grasp, the grasps on which agreement is reported; *all* is the whole
file.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.calibration.flex.acronym_h5 import AcronymGrasps, read_acronym_h5
from grasp_bench.sim.agreement import Agreement, stratified_subset
from grasp_bench.sim.config import SimConfig
from grasp_bench.sim.evaluate import evaluate_objects

TUNING_PER_CLASS = 25
TUNING_SEED = 0
POOLS = ("holdout", "tuning", "all")
_COUNTS = ["tp", "fn", "fp", "tn"]


@dataclass(frozen=True)
class LabelledObject:
    """One ACRONYM file with FleX labels: its name, category and contents."""

    name: str
    category: str
    data: AcronymGrasps


def find_acronym_files(folder: str | Path) -> list[Path]:
    """The `grasps/*.h5` files of an ACRONYM folder, sorted by name.

    Raises:
        GraspBenchError: the folder does not exist or holds no grasp file.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise GraspBenchError(f"{folder}: not a folder")
    files = sorted((folder / "grasps").glob("*.h5"))
    if not files:
        raise GraspBenchError(f"{folder}: no grasps/*.h5 files (expected ACRONYM's layout)")
    return files


def load_labelled_objects(folders: Sequence[str | Path]) -> list[LabelledObject]:
    """Every FleX-labelled object of the folders (meshes resolved against each folder).

    Raises:
        GraspBenchError: a file without FleX labels, or an unreadable file.
    """
    objects = []
    for folder in folders:
        for path in find_acronym_files(folder):
            data = read_acronym_h5(path, folder)
            if data.labels is None:
                raise GraspBenchError(f"{path}: no FleX labels (grasps/qualities/flex/...)")
            objects.append(LabelledObject(path.stem, path.name.split("_")[0], data))
    return objects


def tuning_indices(labels: np.ndarray) -> np.ndarray:
    """Sorted indices of the fixed tuning subset of one object's grasps."""
    return stratified_subset(labels, TUNING_PER_CLASS, TUNING_SEED)


def sample_indices(labels: np.ndarray, n: int | None, pool: str = "holdout", seed: int = 0,
                   stratify: bool = True) -> np.ndarray:
    """Sorted indices of up to `n` grasps of one object drawn from `pool`.

    Args:
        labels: (N,) bool FleX labels.
        n: grasps to draw; None takes the whole pool.
        pool: "holdout" (not in the tuning subset), "tuning" or "all".
        seed: the draw's seed.
        stratify: half positives and half negatives where both exist (the short class is
            topped up from the other); otherwise a uniform draw.
    """
    if pool not in POOLS:
        raise GraspBenchError(f"pool must be one of {POOLS}, got {pool!r}")
    labels = np.asarray(labels, dtype=bool)
    candidates = np.arange(len(labels))
    if pool != "all":
        in_tuning = np.isin(candidates, tuning_indices(labels))
        candidates = candidates[in_tuning if pool == "tuning" else ~in_tuning]
    rng = np.random.default_rng(seed)
    if n is None or n >= len(candidates):
        return candidates
    if not stratify:
        return np.sort(rng.choice(candidates, n, replace=False))
    pos = rng.permutation(candidates[labels[candidates]])
    neg = rng.permutation(candidates[~labels[candidates]])
    n_pos = min(len(pos), max(n // 2, n - len(neg)))
    return np.sort(np.concatenate([pos[:n_pos], neg[: n - n_pos]]))


def simulate_agreement(objects: Sequence[LabelledObject], indices: Sequence[np.ndarray],
                       config: SimConfig = SimConfig(), workers: int | None = None,
                       progress: bool = False) -> pd.DataFrame:
    """Simulate the chosen grasps of every object; one row per grasp.

    Returns:
        Columns `object, category, index, label, success, reason`.
    """
    batches = [(o.data.obj, o.data.grasps[i]) for o, i in zip(objects, indices)]
    verdicts = evaluate_objects(batches, config, workers=workers, progress=progress)
    frames = []
    for obj, idx, found in zip(objects, indices, verdicts):
        frames.append(pd.DataFrame({
            "object": obj.name, "category": obj.category, "index": idx,
            "label": obj.data.labels[idx], "success": [v.success for v in found],
            "reason": [v.reason.value for v in found],
        }))
    return pd.concat(frames, ignore_index=True)


def agreement_table(trials: pd.DataFrame, by: str | None) -> pd.DataFrame:
    """Confusion counts and rates per `by` ("object" or "category"), or pooled when None.

    Args:
        trials: rows of `simulate_agreement`.
    Returns:
        Columns `[by,] n, tp, fn, fp, tn, tpr, tnr, accuracy, balanced`.
    """
    label, success = trials["label"].astype(bool), trials["success"].astype(bool)
    counts = pd.DataFrame({"tp": label & success, "fn": label & ~success,
                           "fp": ~label & success, "tn": ~label & ~success}).astype(int)
    if by is None:
        table = counts.sum().to_frame().T
    else:
        table = counts.groupby(trials[by], sort=True).sum().reset_index()
    table.insert(len(table.columns) - 4, "n", table[_COUNTS].sum(axis=1))
    rates = [Agreement(*(int(r[c]) for c in _COUNTS)) for _, r in table.iterrows()]
    table["tpr"] = [a.tpr for a in rates]
    table["tnr"] = [a.tnr for a in rates]
    table["accuracy"] = [a.accuracy for a in rates]
    table["balanced"] = [a.balanced_accuracy for a in rates]
    return table


def pooled_agreement(trials: pd.DataFrame) -> Agreement:
    """The pooled confusion counts of `simulate_agreement` rows."""
    row = agreement_table(trials, None).iloc[0]
    return Agreement(*(int(row[c]) for c in _COUNTS))
