"""How precisely must a grasp be placed? The simulator's success rate on ground-truth positives
perturbed by a known pose error.

A learned sampler's grasps sit some distance from the nearest ground-truth positive (the
validation curve's nearest-positive errors). This module measures the other half of that
picture: take positives, which the simulator holds (the `oracle` row), move each one's grasp
centre by a random offset of a given root-mean-square length and turn it about that centre by a
random rotation of a given root-mean-square angle, and simulate them. The success rate as a
function of (centre error, rotation error) says which nearest-positive errors a method can
afford on this benchmark, and which failure reasons pose error alone produces.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.spatial.transform import Rotation

from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.runner.objects import BenchObject
from grasp_bench.sim.config import SimConfig
from grasp_bench.sim.evaluate import evaluate_objects

__all__ = [
    "CENTRE_DEPTH", "PoseError", "DEFAULT_LEVELS", "parse_levels", "perturb_grasps", "tolerance_table",
]

CENTRE_DEPTH = 0.10  # m along the approach axis: the point between the fingertips (ACRONYM hand)


@dataclass(frozen=True)
class PoseError:
    """Root-mean-square pose error of one level: |centre offset| in metres, rotation angle in
    degrees (each the RMS over grasps of an isotropic Gaussian draw)."""

    centre_m: float
    rotation_deg: float

    def __post_init__(self) -> None:
        values = (self.centre_m, self.rotation_deg)
        if not all(np.isfinite(v) and v >= 0 for v in values):
            raise GraspBenchError(f"pose errors must be finite and >= 0, got {values[0]} m, {values[1]} deg")

    @property
    def label(self) -> str:
        return f"{100 * self.centre_m:g} cm, {self.rotation_deg:g} deg"


# Centre error alone, rotation error alone, then both at the ratio 1 cm : 5 deg.
DEFAULT_LEVELS = "0:0,0.5:0,1:0,2:0,0:2.5,0:5,0:10,0.5:2.5,1:5,2:10"


def parse_levels(text: str) -> list[PoseError]:
    """'cm:deg,cm:deg,...' -> levels, e.g. '0:0,1:5' (1 cm RMS centre error with 5 deg RMS)."""
    levels = []
    for item in filter(None, (s.strip() for s in text.split(","))):
        try:
            cm, deg = (float(x) for x in item.split(":"))
        except ValueError:
            raise GraspBenchError(f"bad level {item!r}: expected CM:DEG, e.g. 1:5") from None
        levels.append(PoseError(cm / 100.0, deg))
    if not levels:
        raise GraspBenchError("no levels given (expected CM:DEG,CM:DEG,...)")
    return levels


def perturb_grasps(grasps: np.ndarray, error: PoseError, rng: np.random.Generator) -> np.ndarray:
    """Each grasp's centre moved and the hand turned about it, isotropically at random.

    The centre (CENTRE_DEPTH along the approach axis) moves by a Gaussian offset whose length
    has RMS `error.centre_m`; the hand turns about the centre by a Gaussian rotation vector whose
    angle has RMS `error.rotation_deg` (per axis: the RMS / sqrt(3)).

    Args:
        grasps: (n, 4, 4) hand poses, metres.
    Returns:
        (n, 4, 4) perturbed poses.
    """
    n = len(grasps)
    offset = rng.normal(size=(n, 3)) * error.centre_m / np.sqrt(3.0)
    rotvec = rng.normal(size=(n, 3)) * np.radians(error.rotation_deg) / np.sqrt(3.0)
    turn = Rotation.from_rotvec(rotvec).as_matrix()
    out = np.array(grasps, dtype=np.float64, copy=True)
    centre = out[:, :3, 3] + CENTRE_DEPTH * out[:, :3, 2] + offset
    out[:, :3, :3] = turn @ out[:, :3, :3]
    out[:, :3, 3] = centre - CENTRE_DEPTH * out[:, :3, 2]
    return out


def tolerance_table(
    objects: Sequence[BenchObject],
    levels: Sequence[PoseError],
    grasps_per_object: int = 24,
    seed: int = 0,
    config: SimConfig = SimConfig(),
    workers: int | None = None,
    progress: bool = False,
) -> pd.DataFrame:
    """Success rate of perturbed positives per level, all trials in one simulator pool.

    Each object contributes the same `grasps_per_object` positives (a seeded draw) to every
    level, so the levels differ only in the perturbation.

    Returns:
        One row per level: centre_cm, rotation_deg, trials, SR (pooled), SR_objects (mean of the
        per-object rates), then the share of every verdict reason.
    """
    if grasps_per_object < 1:
        raise GraspBenchError(f"grasps per object must be >= 1, got {grasps_per_object}")
    rng = np.random.default_rng(seed)
    batches, keys = [], []
    for obj in objects:
        if len(obj.positives) == 0:
            continue
        count = len(obj.positives)
        base = obj.positives[rng.choice(count, grasps_per_object, replace=count < grasps_per_object)]
        for k, error in enumerate(levels):
            batches.append((obj.sim_object, perturb_grasps(base, error, rng)))
            keys.append((k, obj.object_id))
    if not batches:
        raise GraspBenchError("none of the objects has a ground-truth positive")
    verdicts = evaluate_objects(batches, config, workers=workers, progress=progress)
    trials = pd.DataFrame([{"level": k, "object": oid, "success": v.success, "reason": str(v.reason)}
                           for (k, oid), vs in zip(keys, verdicts) for v in vs])  # fmt: skip
    rows = []
    for k, error in enumerate(levels):
        t = trials[trials.level == k]
        row = {"centre_cm": 100 * error.centre_m, "rotation_deg": error.rotation_deg, "trials": len(t),
               "SR": t.success.mean(), "SR_objects": t.groupby("object").success.mean().mean()}  # fmt: skip
        row.update(t.reason.value_counts(normalize=True).to_dict())
        rows.append(row)
    return pd.DataFrame(rows).fillna(0.0)
