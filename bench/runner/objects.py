"""A benchmark object: what the sampler sees, what the simulator needs, and the ground truth."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from grasp_bench.bench.data.acronym import GraspFile
from grasp_bench.bench.core.interface import ObjectObservation
from grasp_bench.sim.objects import SimObject

__all__ = ["BenchObject", "load_bench_object"]

CLOUD_POINTS = 1024


@dataclass(frozen=True, eq=False)
class BenchObject:
    """One evaluation object.

    Attributes:
        object_id: the grasp file's stem.
        split: the manifest split it came from.
        category: object category.
        observation: the (1024, 3) cloud in the mesh frame and the positives (oracle only).
        sim_object: mesh and mass properties for the simulator.
        positives: (p, 4, 4) ground-truth successful grasps, mesh frame.
        views: (V, P, 3) the dataset's single-view partial clouds (mesh frame), or None when
            the grasp file stores none (`bench.core.observation`).
        observed: (V, p) bool, which positives each view observed (`bench.data.views.
            observed_grasps`: enough of the view's points inside the grasp's centre region), or
            None when the file stores no such mask.
    """

    object_id: str
    split: str
    category: str
    observation: ObjectObservation
    sim_object: SimObject
    positives: np.ndarray
    views: np.ndarray | None = None
    observed: np.ndarray | None = None

    def reference_grasps(self, view: int | None) -> np.ndarray:
        """(q, 4, 4) the ground truth a job's EMD is measured against: every positive for the
        full cloud; for single view `view`, the positives that view observed (as in the GraspMF
        paper's partial-observation protocol), or every positive when the file has no mask."""
        if view is None or self.observed is None:
            return self.positives
        return self.positives[self.observed[view]]


def load_bench_object(grasp_file: GraspFile, split: str, seed: int = 0) -> BenchObject:
    """Bundle a grasp file for the sweep; the cloud is the shipped one or sampled with `seed`."""
    mesh = grasp_file.mesh()
    cloud = grasp_file.extras.get("cloud/points")
    if cloud is None:
        cloud, _ = trimesh.sample.sample_surface(mesh, CLOUD_POINTS, seed=seed)
    positives = grasp_file.positives
    observation = ObjectObservation(grasp_file.object_id, np.asarray(cloud, np.float32), positives)
    sim_object = SimObject.from_mesh(
        mesh, mass=grasp_file.mass, friction=grasp_file.friction, name=grasp_file.path.name
    )
    return BenchObject(
        object_id=grasp_file.object_id,
        split=split,
        category=grasp_file.category,
        observation=observation,
        sim_object=sim_object,
        positives=positives,
        views=grasp_file.extras.get("views/points"),
        observed=_observed_positives(grasp_file),
    )


def _observed_positives(grasp_file: GraspFile) -> np.ndarray | None:
    """`views/observed` (V, n) over every candidate, kept to the positives: (V, p)."""
    observed = grasp_file.extras.get("views/observed")
    if observed is None:
        return None
    observed = np.asarray(observed, dtype=bool)
    return observed[:, grasp_file.success] if observed.shape[1:] == grasp_file.success.shape else None
