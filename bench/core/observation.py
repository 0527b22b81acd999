"""What a method is shown of an object: a surface cloud or one single-view partial cloud.

`--observation full` (the default) shows every method a surface sample of the object drawn for
its (object, seed) alone (`surface_observation`): the same points for every method and T, fresh
points for every seed, so that no result rests on one point set a method may have memorised.
`--observation partial` shows it, in separate jobs, each of the first `--views` single-view
clouds the dataset stores per object (`views/points`, made by `bench.data.views.render_view`:
an orthographic depth camera on a Fibonacci sphere around the object, first hits only), the
partial observation a robot's one depth camera gives. The oracle's reference grasps are the
object's positives either way; the simulator always uses the whole mesh.
"""

from __future__ import annotations

import dataclasses
import hashlib

import numpy as np
import trimesh

from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.core.interface import ObjectObservation

__all__ = ["OBSERVATIONS", "DEFAULT_VIEWS", "CLOUD_VERSION", "partial_observation",
           "surface_observation"]

OBSERVATIONS = ("full", "partial")  # `grasp-bench sweep --observation`, default first
DEFAULT_VIEWS = 3  # single views per object under `partial` (the GraspMF paper's protocol)
CLOUD_VERSION = "surface-sample/v1"  # enters full-cloud job keys: bump when the draw changes
_DOMAIN = b"grasp-bench/cloud/v1"


def surface_observation(observation: ObjectObservation, mesh: trimesh.Trimesh,
                        seed: int) -> ObjectObservation:
    """The observation with its cloud replaced by a fresh area-uniform sample of `mesh`, as many
    points as the stored cloud, drawn from a seed derived from (object id, seed) alone (a sha256
    digest, as `bench.runner.orientation.object_rotation` does): the same for every method, T and
    process.

    Args:
        observation: the object's observation (its reference grasps are kept).
        mesh: the object's surface in the observation's frame (m).
        seed: the job's seed.
    """
    digest = hashlib.sha256(_DOMAIN + b"\0" + observation.object_id.encode() + b"\0"
                            + str(int(seed)).encode()).digest()
    points, _ = trimesh.sample.sample_surface(mesh, len(observation.cloud),
                                              seed=int.from_bytes(digest[:8], "big"))
    return dataclasses.replace(observation, cloud=np.asarray(points, dtype=np.float32))


def partial_observation(observation: ObjectObservation, views: np.ndarray | None,
                        view: int) -> ObjectObservation:
    """The observation with its cloud replaced by stored single view `view`.

    Args:
        observation: the full observation (its reference grasps are kept).
        views: (V, P, 3) the object's stored single-view clouds, or None when it has none.
        view: index into `views`.
    Raises:
        GraspBenchError: the object has no stored views, fewer than `view + 1`, or that view
            saw nothing (an all-zero cloud, as the dataset builder stores an empty view).
    """
    name = observation.object_id
    if views is None or len(views) == 0:
        raise GraspBenchError(f"{name}: the dataset stores no partial views (views/points); "
                              "rebuild it with `grasp-bench data build` or use --observation full")
    if not 0 <= view < len(views):
        raise GraspBenchError(f"{name}: view {view} asked for, but the dataset stores {len(views)} "
                              f"views per object; use --views {len(views)} or fewer")
    cloud = np.asarray(views[view], dtype=np.float32)
    if not np.any(cloud):
        raise GraspBenchError(f"{name}: stored view {view} saw no point of the object")
    return dataclasses.replace(observation, cloud=cloud)
