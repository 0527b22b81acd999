"""The validation curve every learned method's training logs (the trainer's `validate` hook).

Samples grasps with the network being trained, through the method's own sampler, on a few
validation objects, each shown in a few seeded random orientations as the sweep shows objects
(the cloud rotated, the samples mapped back), and compares them with the objects' successful
grasps: per budget T, the mean angle to the nearest positive's rotation (the gripper's
180-degree flip about its approach axis allowed), the mean distance of the grasp centre (10 cm
along the approach) to the nearest positive's centre, and the share of samples within 20 degrees
and 2 cm of one positive.

The validation objects come from the first of the splits `VALIDATION_SPLITS` that the dataset
has: a `val` split, else `real` (the embedded default's: in neither the training split nor the
`id`/`ood` test splits), so the curve never touches the test objects (it only monitors training;
no checkpoint is ever selected on it). A dataset with neither falls back to its `train` objects,
with a warning, which then measures fit rather than generalisation.

The curve also watches memorisation: `train_T{T}_within`, the same share on the first
`train_objects` training objects shown as fresh surface samples (`bench.core.observation.
surface_observation`, seed = the orientation index) instead of their stored clouds. A network
that learns shapes rises there as on its training items; one that learns point sets does not
(`grasp-bench bench memorisation` measures it per object for a checkpoint).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from torch import nn

from grasp_bench.bench.data.manifest import Manifest, load_manifest
from grasp_bench.bench.core.interface import GraspSampler, ObjectObservation
from grasp_bench.bench.runner.metrics import nearest_positive_errors
from grasp_bench.bench.core.observation import surface_observation
from grasp_bench.bench.runner.orientation import grasps_to_object_frame, object_rotation, rotate_observation

__all__ = ["VALIDATION_SPLITS", "nearest_positive_errors", "sampler_validation", "validation_split"]

VALIDATION_SPLITS = ("val", "real")

def validation_split(manifest: Manifest) -> str:
    """The split the validation curve reads (see the module docstring)."""
    for split in VALIDATION_SPLITS:
        if manifest.data["splits"].get(split):
            return split
    warnings.warn(f"{manifest.root}: no {' or '.join(VALIDATION_SPLITS)} split; the validation curve "
                  "uses train objects (fit, not generalisation)", stacklevel=2)  # fmt: skip
    return "train"


def sampler_validation(
    make_sampler: Callable[[nn.Module], GraspSampler],
    data: Path | None,
    split: str | None = None,
    objects: int = 3,
    grasps: int = 50,
    budgets: tuple[int, ...] = (1,),
    orientations: int = 2,
    train_objects: int = 2,
) -> Callable[[nn.Module], dict[str, float]]:
    """A `validate(net)` for the trainer: `make_sampler(net)` wraps the network being trained.

    The objects (the first `objects` of `split` with a positive; default `validation_split`) are
    read on the first call, and
    the sampler is built once, so the hook costs only its sampling. Each object is shown in
    `orientations` random orientations (`bench.runner.orientation.object_rotation(object_id, k)`,
    k = 0, 1, ...). Columns are `T{T}_rot_deg`, `T{T}_centre_cm` and `T{T}_within`, averaged
    over objects and orientations (sampling seed 0), then `train_T{T}_within` over the first
    `train_objects` training objects, each as fresh surface sample k in orientation k.
    """
    state: dict[str, Any] = {}

    def validate(net: nn.Module) -> dict[str, float]:
        if "sampler" not in state:
            manifest = load_manifest(data)
            files = [g for g in manifest.open(split or validation_split(manifest)) if g.success.any()][:objects]
            state["views"] = [(ObjectObservation(g.object_id, g.extras["cloud/points"]),
                               object_rotation(g.object_id, k), g.positives)
                              for g in files for k in range(orientations)]  # fmt: skip
            train = [g for g in manifest.open("train") if g.success.any()][:train_objects]
            state["train"] = [(surface_observation(ObjectObservation(g.object_id, g.extras["cloud/points"]),
                                                   g.mesh(), k), object_rotation(g.object_id, k), g.positives)
                              for g in train for k in range(orientations)]  # fmt: skip
            state["sampler"] = make_sampler(net)
        sampler = state["sampler"]
        with sampler.grad_mode():
            out = _mean_errors(sampler, state["views"], budgets, grasps, "")
            fresh = _mean_errors(sampler, state["train"], budgets, grasps, "train_")
        return {**out, **{k: v for k, v in fresh.items() if k.endswith("_within")}}

    return validate


def _mean_errors(sampler: GraspSampler, views: list[tuple[ObjectObservation, np.ndarray, np.ndarray]],
                 budgets: tuple[int, ...], grasps: int, prefix: str) -> dict[str, float]:
    """`nearest_positive_errors` per budget, averaged over (observation, rotation, positives)
    views, as columns `{prefix}T{T}_{name}` (empty for no views)."""
    rows = []
    for observation, R, positives in views:
        encoding = sampler.encode(rotate_observation(observation, R))
        row = {}
        for T in budgets:
            poses = grasps_to_object_frame(sampler.sample(encoding, n=grasps, T=T, seed=0).poses, R)
            row.update({f"{prefix}T{T}_{k}": v for k, v in nearest_positive_errors(poses, positives).items()})
        rows.append(row)
    return {k: round(float(np.mean([r[k] for r in rows])), 4) for k in rows[0]} if rows else {}
