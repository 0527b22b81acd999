"""`evaluate_grasps`: verdicts for a batch of grasps on one object, over worker processes."""

from __future__ import annotations

import os
from concurrent.futures import as_completed

import numpy as np

from grasp_bench.sim import jobs
from grasp_bench.sim.config import SimConfig
from grasp_bench.sim.decomposition import convex_decomposition
from grasp_bench.sim.engine import TrialWorld
from grasp_bench.sim.inputs import as_grasp_array, check_mesh_limits
from grasp_bench.sim.objects import SimObject
from grasp_bench.sim.pool import WorkerPool
from grasp_bench.sim.precheck import PreChecker, valid_poses
from grasp_bench.sim.verdict import Reason, Verdict

_CHUNKS_PER_WORKER = 4


def evaluate_grasps(
    obj: SimObject,
    grasps: np.ndarray,
    config: SimConfig = SimConfig(),
    workers: int | None = None,
    progress: bool = False,
) -> list[Verdict]:
    """Simulate every grasp on `obj` and return one verdict per grasp, in input order.

    Args:
        obj: the object (its mesh frame is the frame of `grasps`).
        grasps: (n, 4, 4) ACRONYM-convention hand poses (origin at the hand base, +z approach,
            fingers along x) in the object frame, metres.
        config: protocol parameters.
        workers: worker processes; default `os.cpu_count()`. 1 runs in this process.
            Verdicts do not depend on it.
        progress: show a tqdm bar over simulated grasps.
    Returns:
        n `Verdict`s; `verdict.index` is the position in `grasps`.
    Raises:
        InvalidGraspsError: `grasps` is not an (n, 4, 4) float32/float64/integer array.
        InvalidMeshError: the mesh exceeds pybullet's limits for the configured collision shape.
    """
    grasps = as_grasp_array(grasps)
    check_mesh_limits(obj, config)
    reasons: list[Reason | None]
    if config.precheck:
        reasons = PreChecker(obj.vertices, obj.faces).check(grasps, config.pregrasp_offset)
    else:
        reasons = [None if ok else Reason.INVALID_POSE for ok in valid_poses(grasps)]
    todo = np.array([i for i, r in enumerate(reasons) if r is None], dtype=np.int64)
    for index, value in _simulate(obj, grasps, todo, config, workers, progress):
        reasons[index] = Reason(value)
    return [Verdict(i, r) for i, r in enumerate(reasons)]  # type: ignore[arg-type]


def _simulate(obj: SimObject, grasps: np.ndarray, todo: np.ndarray, config: SimConfig,
              workers: int | None, progress: bool) -> list[tuple[int, str]]:
    if len(todo) == 0:
        return []
    workers = max(1, min(workers or os.cpu_count() or 1, len(todo)))
    if config.object_collision == "vhacd":  # fill the cache once, before workers need it
        convex_decomposition(obj.vertices, obj.faces, config.vhacd_resolution)
    bar = _bar(len(todo)) if progress else None
    payload, cfg = obj.to_payload(), config.to_dict()
    results: list[tuple[int, str]] = []
    if workers == 1:
        world = TrialWorld(obj, config)
        try:
            for i in todo:
                results.append((int(i), world.trial(grasps[i]).value))
                if bar is not None:
                    bar.update(1)
        finally:
            world.close()
    else:
        chunks = np.array_split(todo, workers * _CHUNKS_PER_WORKER)
        # Spawned workers that stop at once on an exception (Ctrl-C included) and die with us.
        with WorkerPool(workers, jobs.init_worker, (payload, cfg)) as pool:
            futures = [pool.submit(jobs.run_trials, c, grasps[c]) for c in chunks if len(c)]
            for future in as_completed(futures):
                part = future.result()
                results += part
                if bar is not None:
                    bar.update(len(part))
    if bar is not None:
        bar.close()
    return results


def _bar(total: int):  # noqa: ANN202 - tqdm type
    from tqdm import tqdm

    return tqdm(total=total, unit="grasp", desc="simulating")
