"""The sweep: methods x budgets x objects x seeds, every trial stored, resumable at any moment.

Sampling here, simulation in workers, in alternating phases; latency timed before the workers
start. Why it runs this way: docs/store.md, "How a sweep runs".
"""

from __future__ import annotations

import contextlib
import dataclasses
import subprocess
import time
from collections import deque
from collections.abc import Callable, Iterator
from concurrent.futures import Future
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from grasp_bench import __version__
from grasp_bench.bench.core.atomic import make_out_dir
from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.core.interface import GraspSampler, ObjectObservation
from grasp_bench.bench.core.numerics import SAMPLING_THREADS, numerics_record, pinned_in_effect
from grasp_bench.bench.core.observation import partial_observation, surface_observation
from grasp_bench.bench.core.paths import PACKAGE_ROOT
from grasp_bench.bench.core.threads import pinned_threads
from grasp_bench.bench.data.acronym import read_grasp_file
from grasp_bench.bench.runner import metrics
from grasp_bench.bench.runner.executors import Executor, make_executor
from grasp_bench.bench.runner.filtering import FILTERED_OUT, filtered_sample, row_latency, row_name
from grasp_bench.bench.runner.machine_load import busy_warning
from grasp_bench.bench.runner.native_latency import LatencyRequest, time_natively
from grasp_bench.bench.runner.objects import BenchObject, load_bench_object
from grasp_bench.bench.runner.orientation import (
    grasps_to_object_frame,
    presentation_rotation,
    rotate_observation,
)
from grasp_bench.bench.runner.plan import SweepConfig, _plan
from grasp_bench.bench.runner.store import JobSpec, ResultsStore, TrialRow, one_sweep_at_a_time
from grasp_bench.sim.config import SimConfig
from grasp_bench.sim.evaluate import evaluate_grasps
from grasp_bench.sim.inputs import check_mesh_limits
from grasp_bench.sim.objects import SimObject

__all__ = ["SweepResult", "run_sweep", "simulate_chunk"]

_EMD_STREAM, _EMD_FLOOR_STREAM = 0x454D44, 0x464C52  # seed-sequence keys of the EMD draws
_VERSIONED = ("numpy", "torch", "pybullet", "trimesh", "python-fcl", "pot", "scipy")
_PHASE_CHUNKS_PER_WORKER = 8  # chunks per worker sampled into one phase (its idle tail: < 1 chunk each)


@dataclass
class SweepResult:
    """What a sweep did: jobs planned, skipped as already done, written, failed."""

    store: Path
    planned: int = 0
    skipped: int = 0
    done: int = 0
    failed: list[tuple[JobSpec, str]] = field(default_factory=list)
    skipped_methods: list[str] = field(default_factory=list)  # registered, but no checkpoint
    untimed: dict[tuple[str, int], str] = field(default_factory=dict)  # (method, T) -> timing error
    busy: dict[tuple[str, int], metrics.LatencyStats] = field(default_factory=dict)  # timed while busy

    def busy_warning(self) -> str | None:
        """One warning line when some latency was timed on a busy machine, else None."""
        if not self.busy:
            return None
        worst = max(self.busy.values(), key=lambda s: s.other_load or 0.0)
        timed = ", ".join(f"{m} T={T}" for m, T in self.busy)
        return busy_warning(worst.load, worst.torch_threads, timed)


def simulate_chunk(payload: dict[str, Any], sim_config: dict[str, Any], grasps: np.ndarray) -> list[str]:
    """Worker task: verdict reasons for (k, 4, 4) grasps on one object (pre-check included)."""
    obj = SimObject.from_payload(payload)
    verdicts = evaluate_grasps(obj, grasps, SimConfig.from_dict(sim_config), workers=1)
    return [v.reason.value for v in verdicts]


def _git_revision() -> str | None:
    try:
        out = subprocess.run(
            ["git", "-C", str(PACKAGE_ROOT), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


def _versions() -> dict[str, str]:
    found = {"grasp-bench": __version__}
    for name in _VERSIONED:
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            found[name] = "absent"
    return found


class _Pending:
    """A sampled job whose simulation chunks are in flight; `grasps` is its N (a filtered job's
    poses may be fewer: the rest are `filtered_out` trials)."""

    def __init__(self, job: JobSpec, poses: np.ndarray, sample: dict[str, Any], futures: list[Future],
                 grasps: int):
        self.job, self.poses, self.sample, self.futures, self.grasps = job, poses, sample, futures, grasps

    def ready(self) -> bool:
        return all(f.done() for f in self.futures)

    def trials(self) -> list[TrialRow]:
        reasons = [r for f in self.futures for r in f.result()]
        rows = [TrialRow(i, r == "success", r, self.poses[i]) for i, r in enumerate(reasons)]
        missing = np.full((4, 4), np.nan)  # no grasp: nothing was simulated
        return rows + [TrialRow(i, False, FILTERED_OUT, missing) for i in range(len(rows), self.grasps)]


def _sample_job(
    sampler: GraspSampler, encoding: Any, obj: BenchObject, job: JobSpec, config: SweepConfig,
    latency: metrics.LatencyStats | None, rotation: np.ndarray, cloud: np.ndarray,
) -> tuple[np.ndarray, dict[str, Any]]:
    """Sample the job's grasps from the encoding of the object presented rotated by `rotation`
    (through its cloud filter, against `cloud` (N, 3), the points shown, when it has one), map
    them back to the object frame, and score the set against the ground truth.

    Returns:
        (grasps, 4, 4) float64 poses in the object frame (fewer when filtered), and the job's
        `samples` columns.
    """
    sample: dict[str, Any] = {"emd": None, "emd_floor": None, **_latency_columns(latency)}
    if job.filter is None:
        result = sampler.sample(encoding, n=config.grasps, T=job.T, seed=job.seed)
        if result.poses.shape != (config.grasps, 4, 4):
            raise GraspBenchError(f"returned poses of shape {result.poses.shape}, expected ({config.grasps}, 4, 4)")
        drawn, sample["nfe"] = result.poses, result.nfe
    else:
        kept = filtered_sample(sampler, encoding, cloud, config.grasps, job.T, job.seed,
                               config.cloud_filter(job.filter), config.oversample)
        drawn, sample["nfe"] = kept.poses, kept.nfe
        sample["oversample"], sample["survivors"] = config.oversample, kept.survivors
    # canonical: the poses exactly as returned (a product with the identity would turn inf into NaN)
    poses = drawn if job.orientation == "canonical" else grasps_to_object_frame(drawn, rotation)
    finite = np.isfinite(poses).all(axis=(1, 2))
    truth = obj.reference_grasps(job.view)  # a single view: the positives it observed
    if len(truth) and finite.any():
        # Streams of their own: a sampler seeded with job.seed (the oracle) must not draw the
        # very reference set it is compared with.
        rng = np.random.default_rng([job.seed, _EMD_STREAM])
        reference = truth[rng.integers(0, len(truth), size=config.grasps)]
        sample["emd"] = _finite_or_none(metrics.emd(poses[finite], reference))
        sample["emd_floor"] = _finite_or_none(
            metrics.gt_emd_floor(truth, config.grasps, seed=[job.seed, _EMD_FLOOR_STREAM]))
    return poses, sample


def _finite_or_none(value: float) -> float | None:
    """A metric as stored: missing (NULL) when it could not be computed, never a NaN or a 0."""
    return value if np.isfinite(value) else None


def _latency_columns(latency: metrics.LatencyStats | None) -> dict[str, Any]:
    """The `samples` columns of a latency measurement (None each when it was not measured)."""
    return {
        "latency_ms": latency.median_ms if latency else None,
        "latency_iqr_ms": latency.iqr_ms if latency else None,
        "torch_threads": latency.torch_threads if latency else None,
        "other_load": latency.other_load if latency else None,
        "latency_busy": latency.busy if latency else None,
    }


def _progress(total: int) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, unit="job", desc="sweep", dynamic_ncols=True)


def _time_here(job: JobSpec, sampler_for: Callable[[str], GraspSampler], presented: Callable, config: SweepConfig,
               timing: dict[str, Any]) -> metrics.LatencyStats | str:
    """A job's (method, T) latency timed in this process: its stats, or the error that stopped it."""
    try:
        check = None if job.filter is None else config.cloud_filter(job.filter)
        return row_latency(sampler_for(job.sampler), presented(job)[1], config.grasps, job.T, check,
                           config.oversample, **timing)
    except Exception as exc:  # noqa: BLE001 - reported; the jobs still run and are re-timed later
        return str(exc) if isinstance(exc, GraspBenchError) else f"{type(exc).__name__}: {exc}"


def _time_natively(jobs: list[JobSpec], presented: Callable, by_name: dict[str, Any], config: SweepConfig,
                   timing: dict[str, Any]) -> list[metrics.LatencyStats | str]:
    """Every job's (method, T) latency timed in one child process under the CPU's own kernels."""
    requests = []
    for job in jobs:
        observation = presented(job)[1]
        check = None if job.filter is None else dataclasses.asdict(config.cloud_filter(job.filter))
        row = by_name[job.sampler]  # its registered method, loaded from its own checkpoint
        requests.append(LatencyRequest(row.entry.name, None if row.checkpoint is None else str(row.checkpoint), job.T,
                                       config.grasps, observation.object_id, observation.cloud,
                                       observation.reference_grasps, check, config.oversample))
    try:
        return time_natively(requests, config.device, **timing)
    except GraspBenchError as exc:
        return [str(exc)] * len(jobs)


def run_sweep(
    config: SweepConfig,
    progress: bool = True,
    on_job: Callable[[JobSpec], None] | None = None,
) -> SweepResult:
    """Run (or resume) a sweep into `config.out/results.sqlite`.

    Args:
        on_job: called after each job is written (tests use it to interrupt a sweep).
    """
    skipped: list[str] = []
    manifest, methods, split_files, jobs = _plan(config, skipped)
    store_path = make_out_dir(config.out) / "results.sqlite"
    result = SweepResult(store=store_path, planned=len(jobs), skipped_methods=skipped)
    with one_sweep_at_a_time(store_path), contextlib.closing(ResultsStore(store_path)) as store:
        finished = store.finished_keys()
        todo = [j for j in jobs if j.key not in finished]
        untimed = store.keys_without_latency({j.key for j in jobs} & finished)
        retime = [j for j in jobs if j.key in untimed]  # done, but their latency is missing
        result.skipped = len(jobs) - len(todo)
        if not todo and not retime:
            return result
        rows = [(m, row_name(m.name, f), f) for m in methods for f in config.filters]
        described = {**config.describe(), "native_T": {name: m.cls.native_T for m, name, _ in rows},
                     "method_info": {name: {**m.cls.report_info(), **(m.series or {}),
                                            **({"filter": f} if name != m.name else {})}
                                     for m, name, f in rows},
                     "data_dir": str(manifest.root.resolve()), "manifest_hash": manifest.hash,
                     "numerics": numerics_record()}
        run_id = store.start_run(
            described, _versions(),
            {m.name: m.checkpoint_sha256 for m in methods}, config.sim.to_dict(), _git_revision(),
        )  # fmt: skip
        store.record_plan(run_id, jobs)
        executor = make_executor(config.backend, config.workers, config.address)
        bar = _progress(len(todo)) if progress and todo else None
        try:
            _drive(config, manifest, methods, split_files, todo, retime, store, run_id, executor, result,
                   bar, on_job)  # fmt: skip
        except BaseException:  # Ctrl-C, SIGTERM, an error: stop the workers now, keep what is written
            executor.shutdown(abort=True)
            raise
        else:
            executor.shutdown()
        finally:
            if bar is not None:
                bar.close()
    return result


def _drive(config, manifest, methods, split_files, todo, retime, store, run_id, executor: Executor, result,
           bar, on_job):
    """Time the latencies, then alternate: sample a batch of jobs, simulate it, write each job."""
    by_name = {m.name: m for m in methods}
    paths = {(s, p.stem): p for s, files in split_files.items() for p in files}
    objects: dict[tuple[str, str], BenchObject] = {}
    payloads: dict[tuple[str, str], dict[str, Any]] = {}
    sim_cfg = config.sim.to_dict()
    samplers: dict[str, GraspSampler] = {}
    encodings: dict[tuple[str, str, str, int | None, int | None], Any] = {}
    phase_chunks = _PHASE_CHUNKS_PER_WORKER * executor.workers
    trials_done, started = 0, time.perf_counter()

    def finish(p: _Pending) -> None:
        nonlocal trials_done
        try:
            trials = p.trials()
        except Exception as exc:  # noqa: BLE001 - a crashed worker fails its job only
            store.write_failure(run_id, p.job, f"simulation: {type(exc).__name__}: {exc}")
            result.failed.append((p.job, str(exc)))
        else:
            store.write_job(run_id, p.job, trials, p.sample)
            result.done += 1
            trials_done += len(trials)
        if bar is not None:
            rate = trials_done / max(time.perf_counter() - started, 1e-9)
            bar.set_postfix_str(f"{rate:.1f} trials/s", refresh=False)
            bar.update(1)
        if on_job is not None:
            on_job(p.job)

    def simulate(batch: list[tuple[JobSpec, np.ndarray, dict[str, Any]]]) -> None:
        """Hand the batch's chunks to the workers and write each job, oldest first, when it is back."""
        pending = deque()
        for job, poses, sample in batch:
            chunks = [poses[i : i + config.chunk] for i in range(0, len(poses), config.chunk)]
            futures = [executor.submit(simulate_chunk, payloads[(job.split, job.object)], sim_cfg, c)
                       for c in chunks]  # fmt: skip
            pending.append(_Pending(job, poses, sample, futures, config.grasps))
        while pending:
            finish(pending.popleft())
        batch.clear()

    load_errors: dict[str, str] = {}
    clouds: dict[tuple[str, str, int], ObjectObservation] = {}  # (split, object, seed) -> shown

    def bench_object(key: tuple[str, str]) -> BenchObject:
        if key not in objects:
            obj = load_bench_object(read_grasp_file(paths[key], manifest.mesh_root), key[0])
            check_mesh_limits(obj.sim_object, config.sim,  # here, not in every worker
                              remedy="simplify the mesh (the sweep simulates exact meshes)")
            objects[key], payloads[key] = obj, obj.sim_object.to_payload()
        return objects[key]

    def presented(job: JobSpec) -> tuple[np.ndarray, ObjectObservation]:
        """The job's rotation R and its observation (full cloud or one view) rotated by it."""
        R = presentation_rotation(job.orientation, job.object, job.seed)
        obj = bench_object((job.split, job.object))
        if job.view is None:
            key = (job.split, job.object, job.seed)
            if key not in clouds:
                clouds[key] = surface_observation(obj.observation, obj.sim_object.trimesh(), job.seed)
            observation = clouds[key]
        else:
            observation = partial_observation(obj.observation, obj.views, job.view)
        return R, observation if job.orientation == "canonical" else rotate_observation(observation, R)

    def sampler_for(name: str) -> GraspSampler:
        if name in load_errors:  # a fresh error per job, not one instance raised again and again
            raise GraspBenchError(load_errors[name])
        if name not in samplers:
            m = by_name[name]
            try:
                samplers[name] = m.cls.load(m.checkpoint, device=config.device)
            except Exception as exc:  # noqa: BLE001 - recorded per job, the sweep goes on
                load_errors[name] = f"loading failed: {type(exc).__name__}: {exc}"
                raise GraspBenchError(load_errors[name]) from exc
        return samplers[name]

    # Latency is timed once per (method, T) before the first chunk is submitted (the worker
    # processes start with it), so nothing of this sweep competes with the sampler for the
    # cores while it is measured (and no other sweep: the store is held by this one). A pinned
    # sweep on the CPU times in a child process under the CPU's own kernels (the latency a
    # deployment waits for; `native_latency`). A job stored without a latency is timed again by
    # the next run.
    timing = dict(warmup=config.latency_warmup, repeats=config.latency_repeats, threads=config.latency_threads)
    to_time: dict[tuple[str, int], JobSpec] = {}
    for job in [*todo, *retime]:
        to_time.setdefault((job.method, job.T), job)  # timed on its first job's object as presented
    if pinned_in_effect() and config.device == "cpu":
        timed = _time_natively(list(to_time.values()), presented, by_name, config, timing)
    else:
        timed = [_time_here(job, sampler_for, presented, config, timing) for job in to_time.values()]
    latencies: dict[tuple[str, int], metrics.LatencyStats] = {}
    for job, stats in zip(to_time.values(), timed):
        if isinstance(stats, str):  # reported; the jobs still run and are re-timed later
            result.untimed[(job.method, job.T)] = stats
            continue
        latencies[(job.method, job.T)] = stats
        if stats.busy:
            result.busy[(job.method, job.T)] = stats
    for job in retime:
        if (job.method, job.T) in latencies:
            store.set_latency(job.key, _latency_columns(latencies[(job.method, job.T)]))

    batch: list[tuple[JobSpec, np.ndarray, dict[str, Any]]] = []
    for job in todo:
        try:
            sampler = sampler_for(job.sampler)
            R, observation = presented(job)
            # The full cloud is a fresh surface sample per seed, and under `random` its rotation
            # too; only a canonical single view is the same for every seed.
            same_every_seed = job.orientation == "canonical" and job.view is not None
            ekey = (job.sampler, job.split, job.object, None if same_every_seed else job.seed, job.view)
            # One thread: torch splits some reductions by its thread count, so a job sampled with
            # another count (another machine's cores) would round otherwise (bench.core.numerics).
            with sampler.grad_mode(), pinned_threads(SAMPLING_THREADS):  # grad: as `bench latency` times it
                if ekey not in encodings:
                    encodings[ekey] = sampler.encode(observation)
                poses, sample = _sample_job(sampler, encodings[ekey], objects[(job.split, job.object)],
                                            job, config, latencies.get((job.method, job.T)), R,
                                            observation.cloud)  # fmt: skip
        except Exception as exc:  # noqa: BLE001 - a broken method fails its jobs, not the sweep
            message = f"{type(exc).__name__}: {exc}" if not isinstance(exc, GraspBenchError) else str(exc)
            store.write_failure(run_id, job, message)
            result.failed.append((job, message))
            if bar is not None:
                bar.update(1)
            continue
        batch.append((job, poses, sample))
        if sum(-(-len(p) // config.chunk) for _, p, _ in batch) >= phase_chunks:
            simulate(batch)
    simulate(batch)


def iter_failures(result: SweepResult) -> Iterator[str]:
    """One line per failed job for the end-of-sweep summary."""
    for job, message in result.failed:
        yield f"{job.method} T={job.T} {job.split}/{job.object} seed={job.seed}: {message}"
