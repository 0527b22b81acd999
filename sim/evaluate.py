"""Verdicts for batches of grasps on one or many objects, over worker processes.

`evaluate_grasps` serves one object; `evaluate_objects` serves many in one pool, so a folder of
objects (calibration, agreement tables) pays for the worker start-up once. Worker processes keep
their pybullet worlds between chunks (`jobs.world_for`).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from concurrent.futures import as_completed

import numpy as np

from grasp_bench.sim import jobs
from grasp_bench.sim.config import SimConfig
from grasp_bench.sim.decomposition import prepare_collision
from grasp_bench.sim.inputs import as_grasp_array, check_mesh_limits
from grasp_bench.sim.objects import SimObject
from grasp_bench.sim.pool import WorkerPool
from grasp_bench.sim.precheck import PreChecker, valid_poses
from grasp_bench.sim.verdict import Reason, Verdict

_CHUNKS_PER_WORKER = 4
_MAX_CHUNK = 64  # grasps per task: small enough to balance objects of very different cost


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
    return evaluate_objects([(obj, grasps)], config, workers, progress)[0]


def evaluate_objects(
    batches: Sequence[tuple[SimObject, np.ndarray]],
    config: SimConfig = SimConfig(),
    workers: int | None = None,
    progress: bool = False,
) -> list[list[Verdict]]:
    """`evaluate_grasps` for several objects in one worker pool.

    Args:
        batches: (object, (n_i, 4, 4) grasps) pairs.
        config, workers, progress: as for `evaluate_grasps`.
    Returns:
        One verdict list per batch, each in its input order.
    Raises:
        InvalidGraspsError, InvalidMeshError: as for `evaluate_grasps`, before any simulation.
    """
    arrays = [as_grasp_array(grasps) for _, grasps in batches]
    for obj, _ in batches:
        check_mesh_limits(obj, config)
    reasons: list[list[Reason | None]] = []
    tasks: list[tuple[int, np.ndarray]] = []  # (batch, indices still to simulate)
    for b, ((obj, _), grasps) in enumerate(zip(batches, arrays)):
        checked = precheck(obj, grasps, config)
        reasons.append(checked)
        todo = np.array([i for i, r in enumerate(checked) if r is None], dtype=np.int64)
        if len(todo):
            tasks.append((b, todo))
    objects = [obj for obj, _ in batches]
    for b, index, value in _simulate(objects, arrays, tasks, config, workers, progress):
        reasons[b][index] = Reason(value)
    return [[Verdict(i, r) for i, r in enumerate(rs)] for rs in reasons]  # type: ignore[arg-type]


def precheck(obj: SimObject, grasps: np.ndarray, config: SimConfig = SimConfig()) -> list[Reason | None]:
    """The verdict each (n, 4, 4) grasp gets before any physics (`collision_at_start`,
    `nothing_between_fingers`, `invalid_pose`), or None for a grasp to simulate; with
    `config.precheck` off, only invalid poses are caught."""
    if config.precheck:
        return PreChecker(obj.vertices, obj.faces).check(grasps, config.pregrasp_offset)
    return [None if ok else Reason.INVALID_POSE for ok in valid_poses(grasps)]


def _chunks(tasks: list[tuple[int, np.ndarray]], workers: int) -> list[tuple[int, np.ndarray]]:
    """Split each object's grasps so that every worker gets several chunks to balance load."""
    total = sum(len(todo) for _, todo in tasks)
    size = max(1, min(_MAX_CHUNK, -(-total // (workers * _CHUNKS_PER_WORKER))))
    return [(b, todo[s:s + size]) for b, todo in tasks for s in range(0, len(todo), size)]


def _simulate(objects: list[SimObject], grasps: list[np.ndarray],
              tasks: list[tuple[int, np.ndarray]], config: SimConfig, workers: int | None,
              progress: bool) -> list[tuple[int, int, str]]:
    total = sum(len(todo) for _, todo in tasks)
    if total == 0:
        return []
    workers = max(1, min(workers or os.cpu_count() or 1, total))
    if config.object_collision != "mesh":  # fill the cache once, before workers need it
        for b, _ in tasks:
            prepare_collision(objects[b].vertices, objects[b].faces, config)
    bar = _bar(total) if progress else None
    cfg = config.to_dict()
    results: list[tuple[int, int, str]] = []
    if workers == 1:
        for b, todo in tasks:
            world = jobs.world_for(objects[b], config)
            for i in todo:
                results.append((b, int(i), world.trial(grasps[b][i]).value))
                if bar is not None:
                    bar.update(1)
    else:
        payloads = {b: objects[b].to_payload() for b, _ in tasks}
        # Spawned workers that stop at once on an exception (Ctrl-C included) and die with us.
        with WorkerPool(workers) as pool:
            futures = {pool.submit(jobs.run_trials, payloads[b], cfg, c, grasps[b][c]): b
                       for b, c in _chunks(tasks, workers)}
            for future in as_completed(futures):
                part = future.result()
                results += [(futures[future], i, value) for i, value in part]
                if bar is not None:
                    bar.update(len(part))
    if bar is not None:
        bar.close()
    return results


def _bar(total: int):  # noqa: ANN202 - tqdm type
    from tqdm import tqdm

    return tqdm(total=total, unit="grasp", desc="simulating")
