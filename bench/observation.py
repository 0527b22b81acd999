"""What a method is shown of an object: its full surface cloud or one single-view partial cloud.

`--observation full` (the default) shows every method the object's stored surface cloud.
`--observation partial` shows it, in separate jobs, each of the first `--views` single-view
clouds the dataset stores per object (`views/points`, made by `bench.data.views.render_view`:
an orthographic depth camera on a Fibonacci sphere around the object, first hits only), the
partial observation a robot's one depth camera gives. The oracle's reference grasps are the
object's positives either way; the simulator always uses the whole mesh.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from grasp_bench.bench.errors import GraspBenchError
from grasp_bench.bench.interface import ObjectObservation

__all__ = ["OBSERVATIONS", "DEFAULT_VIEWS", "partial_observation"]

OBSERVATIONS = ("full", "partial")  # `grasp-bench sweep --observation`, default first
DEFAULT_VIEWS = 3  # single views per object under `partial` (the GraspMF paper's protocol)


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
