"""Has a checkpoint learnt its training objects' shapes, or the point sets it was shown?

For each training object, the checkpoint samples grasps for the object's stored cloud (the
points a training loop that reuses one cloud would show at every step) and for fresh surface
samples of the same mesh (`bench.core.observation.surface_observation`, as a sweep draws them), the
object in its stored pose, and each set is scored by the share of samples within 20 degrees and
2 cm of a stored positive (`bench.runner.metrics.nearest_positive_errors`). A network that
learnt the shape scores about the same on both (ratio fresh / stored near 1); one that learnt
the points falls on the fresh samples.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from grasp_bench.bench.data.manifest import load_manifest
from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.core.interface import GraspSampler, ObjectObservation
from grasp_bench.bench.core.observation import surface_observation
from grasp_bench.bench.runner.metrics import nearest_positive_errors

__all__ = ["MemorisationRow", "memorisation_rows"]


@dataclass(frozen=True)
class MemorisationRow:
    """One training object: within shares on its stored cloud and on fresh samples."""

    object_id: str
    stored: float
    fresh: tuple[float, ...]

    @property
    def fresh_mean(self) -> float:
        return float(np.mean(self.fresh))

    @property
    def ratio(self) -> float:
        """fresh / stored within share (NaN when the stored cloud's share is 0)."""
        return self.fresh_mean / self.stored if self.stored > 0 else float("nan")


def memorisation_rows(sampler: GraspSampler, data: Path | None = None, objects: list[str] | None = None,
                      samples: int = 3, T: int | None = None, grasps: int = 100) -> list[MemorisationRow]:
    """The within shares of `sampler` on a dataset's `train` objects (all, or those named).

    Args:
        sampler: a loaded sampler. data: dataset folder (default: the embedded one).
        objects: object ids (or unique prefixes, e.g. `CellPhone_00`) to probe; None: all.
        samples: fresh surface samples per object (seeds 0 .. samples - 1).
        T: budget (default: the sampler's native one). grasps: samples per cloud.
    Raises:
        GraspBenchError: a named object is not in the `train` split, or matches several.
    """
    files = [g for g in load_manifest(data).open("train") if g.success.any()]
    if objects is not None:
        chosen = []
        for name in objects:
            matches = [g for g in files if g.object_id == name] or \
                [g for g in files if g.object_id.startswith(name)]
            if len(matches) != 1:
                known = ", ".join(g.object_id for g in files[:6])
                raise GraspBenchError(f"--objects {name!r} names {len(matches)} train objects "
                                      f"with positives (e.g. {known}, …)")
            chosen.append(matches[0])
        files = chosen
    budget = T or sampler.native_T
    rows = []
    with sampler.grad_mode():
        for g in files:
            stored = ObjectObservation(g.object_id, np.asarray(g.extras["cloud/points"], np.float32))
            mesh, shares = g.mesh(), []
            for observation in [stored] + [surface_observation(stored, mesh, k) for k in range(samples)]:
                poses = sampler.sample(sampler.encode(observation), n=grasps, T=budget, seed=0).poses
                shares.append(nearest_positive_errors(poses, g.positives)["within"])
            rows.append(MemorisationRow(g.object_id, shares[0], tuple(shares[1:])))
    return rows
