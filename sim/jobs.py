"""Module-level worker functions (picklable by reference for process pools and Ray).

Only numpy arrays and plain dicts cross process boundaries; each worker process builds its own
pybullet client inside `init_worker` (pybullet clients cannot be pickled or forked safely).
"""

from __future__ import annotations

import numpy as np

from grasp_bench.sim.config import SimConfig
from grasp_bench.sim.engine import TrialWorld
from grasp_bench.sim.objects import SimObject

_WORLD: TrialWorld | None = None


def init_worker(payload: dict[str, object], config: dict[str, object]) -> None:
    """Process-pool initializer: build this process's world for one object and config.

    Args:
        payload: `SimObject.to_payload()`.
        config: `SimConfig.to_dict()`.
    """
    global _WORLD
    if _WORLD is not None:
        _WORLD.close()
    _WORLD = TrialWorld(SimObject.from_payload(payload), SimConfig.from_dict(config))


def run_trials(indices: np.ndarray, grasps: np.ndarray) -> list[tuple[int, str]]:
    """Simulate grasps in the world built by `init_worker`.

    Args:
        indices: (k,) positions of the grasps in the caller's batch.
        grasps: (k, 4, 4) valid, pre-checked grasp poses in the object frame.
    Returns:
        k pairs (index, reason value).
    """
    if _WORLD is None:
        raise RuntimeError("run_trials called before init_worker in this process")
    return [(int(i), _WORLD.trial(g).value) for i, g in zip(indices, grasps)]


def simulate_batch(payload: dict[str, object], config: dict[str, object],
                   indices: np.ndarray, grasps: np.ndarray) -> list[tuple[int, str]]:
    """Stateless variant of `init_worker` + `run_trials` (one world per call, e.g. a Ray task)."""
    world = TrialWorld(SimObject.from_payload(payload), SimConfig.from_dict(config))
    try:
        return [(int(i), world.trial(g).value) for i, g in zip(indices, grasps)]
    finally:
        world.close()
