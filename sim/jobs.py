"""Module-level worker functions (picklable by reference for process pools and Ray).

Only numpy arrays and plain dicts cross process boundaries. Each process keeps the pybullet
worlds it built in a small cache keyed by (object key, config fingerprint), so a worker that
simulates many chunks of one object, or a sweep process that simulates one object under many
methods and budgets, builds each world once (pybullet clients cannot be pickled or forked).
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np

from grasp_bench.sim.config import SimConfig
from grasp_bench.sim.engine import TrialWorld
from grasp_bench.sim.objects import SimObject

_CACHE_SIZE = 4  # worlds kept per process (each holds one object's collision shape)
_WORLDS: OrderedDict[tuple[str, str], TrialWorld] = OrderedDict()


def world_for(obj: SimObject, config: SimConfig) -> TrialWorld:
    """This process's world for (obj, config), built on first use and reused afterwards.

    Reuse is safe: each trial creates a fresh object body, so a verdict does not depend on the
    trials that ran before it in the same world (tests/sim/test_protocol.py checks this).
    """
    key = (obj.key(), config.fingerprint())
    world = _WORLDS.get(key)
    if world is None:
        world = TrialWorld(obj, config)
        _WORLDS[key] = world
        while len(_WORLDS) > _CACHE_SIZE:
            _, old = _WORLDS.popitem(last=False)
            old.close()
    else:
        _WORLDS.move_to_end(key)
    return world


def run_trials(payload: dict[str, object], config: dict[str, object], indices: np.ndarray,
               grasps: np.ndarray) -> list[tuple[int, str]]:
    """Simulate pre-checked grasps on one object in this process's cached world.

    Args:
        payload: `SimObject.to_payload()`.
        config: `SimConfig.to_dict()`.
        indices: (k,) positions of the grasps in the caller's batch.
        grasps: (k, 4, 4) valid, pre-checked grasp poses in the object frame.
    Returns:
        k pairs (index, reason value).
    """
    world = world_for(SimObject.from_payload(payload), SimConfig.from_dict(config))
    return [(int(i), world.trial(g).value) for i, g in zip(indices, grasps)]
