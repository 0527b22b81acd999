"""The validation curve every learned method's training logs (the trainer's `validate` hook).

Samples grasps with the network being trained, through the method's own sampler, on a few
objects of a dataset split, and compares them with the objects' successful grasps: per budget
T, the mean angle to the nearest positive's rotation (the gripper's 180-degree flip about its
approach axis allowed), the mean distance of the grasp centre (10 cm along the approach) to the
nearest positive's centre, and the share of samples within 20 degrees and 2 cm of one positive.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from torch import nn

from grasp_bench.bench.interface import GraspSampler, ObjectObservation

__all__ = ["nearest_positive_errors", "sampler_validation"]

_FLIP_Z = np.diag([-1.0, -1.0, 1.0])
CENTRE_DEPTH = 0.10  # m along the approach axis, between the fingers


def _centres(poses: np.ndarray) -> np.ndarray:
    return poses[:, :3, 3] + CENTRE_DEPTH * poses[:, :3, 2]


def nearest_positive_errors(poses: np.ndarray, positives: np.ndarray, max_deg: float = 20.0,
                            max_m: float = 0.02) -> dict[str, float]:  # fmt: skip
    """Nearest-positive errors of sampled grasps.

    Args:
        poses: (n, 4, 4) samples; positives: (m, 4, 4) successful grasps, same frame.
    Returns:
        rot_deg (mean over samples of the smallest angle to any positive, flip allowed),
        centre_cm (mean smallest centre distance) and within (share of samples with one positive
        within `max_deg` and `max_m` at once).
    """
    R, Rp = poses[:, :3, :3], positives[:, :3, :3]
    cos = []
    for flip in (np.eye(3), _FLIP_Z):
        trace = np.einsum("nij,mij->nm", R, Rp @ flip)  # tr(R_i^T R_j)
        cos.append(np.clip((trace - 1.0) / 2.0, -1.0, 1.0))
    angle = np.degrees(np.arccos(np.maximum(*cos)))  # (n, m)
    dist = np.linalg.norm(_centres(poses)[:, None] - _centres(positives)[None], axis=-1)
    within = ((angle <= max_deg) & (dist <= max_m)).any(axis=1)
    return {"rot_deg": float(angle.min(1).mean()), "centre_cm": float(100 * dist.min(1).mean()),
            "within": float(within.mean())}  # fmt: skip


def sampler_validation(
    make_sampler: Callable[[nn.Module], GraspSampler],
    data: Path | None,
    split: str = "train",
    objects: int = 2,
    grasps: int = 50,
    budgets: tuple[int, ...] = (1,),
) -> Callable[[nn.Module], dict[str, float]]:
    """A `validate(net)` for the trainer: `make_sampler(net)` wraps the network being trained.

    The objects (the first `objects` of `split` with a positive) are read on the first call, and
    the sampler is built once, so the hook costs only its sampling. Columns are
    `T{T}_rot_deg`, `T{T}_centre_cm` and `T{T}_within`, averaged over the objects (seed 0).
    """
    state: dict[str, Any] = {}

    def validate(net: nn.Module) -> dict[str, float]:
        if "sampler" not in state:
            from grasp_bench.bench.data.manifest import load_manifest

            files = [g for g in load_manifest(data).open(split) if g.success.any()][:objects]
            state["objects"] = [(ObjectObservation(g.object_id, g.extras["cloud/points"]), g.positives)
                                for g in files]  # fmt: skip
            state["sampler"] = make_sampler(net)
        sampler, rows = state["sampler"], []
        with sampler.grad_mode():
            for observation, positives in state["objects"]:
                encoding = sampler.encode(observation)
                row = {}
                for T in budgets:
                    poses = sampler.sample(encoding, n=grasps, T=T, seed=0).poses
                    row.update({f"T{T}_{k}": v for k, v in nearest_positive_errors(poses, positives).items()})
                rows.append(row)
        return {k: round(float(np.mean([r[k] for r in rows])), 4) for k in rows[0]} if rows else {}

    return validate
