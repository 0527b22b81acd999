"""A sweep's plan: its arguments (`SweepConfig`), the methods it runs, and every job with the key
that names its result (`plan_jobs`); `bench.runner.sweep` drives the plan.

Why each key holds what it holds: docs/store.md.
"""

from __future__ import annotations

import numbers
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from grasp_bench.bench.core import registry
from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.core.interface import GraspSampler
from grasp_bench.bench.core.limits import MAX_SWEEP_GRASPS
from grasp_bench.bench.core.numerics import numerics_key
from grasp_bench.bench.core.observation import CLOUD_VERSION, DEFAULT_VIEWS, OBSERVATIONS
from grasp_bench.bench.data.acronym import read_grasp_file
from grasp_bench.bench.data.manifest import Manifest, load_manifest
from grasp_bench.bench.runner.filtering import row_name
from grasp_bench.bench.core.hashing import file_sha256
from grasp_bench.bench.runner.orientation import ORIENTATIONS
from grasp_bench.bench.runner.series import kept_step_folders, series_record, series_row
from grasp_bench.bench.runner.store import JobSpec, job_key
from grasp_bench.sim.cloud_filter import DEFAULT_MARGIN_M, DEFAULT_MIN_POINTS, NO_FILTER, CloudFilter, parse_filter
from grasp_bench.sim.config import SimConfig

__all__ = ["SweepConfig", "plan_jobs", "planned_jobs"]


@dataclass(frozen=True)
class SweepConfig:
    """Arguments of `grasp-bench sweep` (defaults are the CLI's)."""

    out: Path = Path("runs/default")
    methods: tuple[str, ...] | None = None  # None: every non-variant method with a checkpoint; ("all",): variants too
    budgets: tuple[int, ...] = (1, 2, 5, 10)
    splits: tuple[str, ...] = ("id", "ood")
    objects: int | None = None  # first K objects of each split; None: all
    grasps: int = 25  # the CLI's default (the main job's size); published results use 100
    seeds: tuple[int, ...] = (0,)
    workers: int | None = None
    backend: str = "local"
    address: str | None = None
    data: Path | None = None
    checkpoints: Path | None = None
    series: Path | None = None  # a training run's folder: every kept checkpoint as a row NAME@STEP
    latency_warmup: int = 10
    latency_repeats: int = 5
    latency_threads: int = 1  # torch threads while latency is timed
    orientation: str = "random"  # how each (object, seed) is presented: bench.runner.orientation
    observation: str = "full"  # the full cloud, or each of `views` single views: bench.core.observation
    views: int = DEFAULT_VIEWS  # single views per object under observation="partial"
    device: str = "cpu"  # torch device of the samplers (a `bench.core.devices.resolve_device` result)
    chunk: int = 25  # grasps per simulation task
    sim: SimConfig = field(default_factory=SimConfig)
    filters: tuple[str, ...] = (NO_FILTER,)  # each a `--filter` name: one row of jobs per method and filter
    oversample: int = 4  # K: a filtered job's method draws K x grasps
    filter_margin: float = DEFAULT_MARGIN_M  # the collision check's growth of the hand (m)
    filter_min_points: int = DEFAULT_MIN_POINTS  # the empty check's fewest closing-region points

    def __post_init__(self) -> None:
        """Refuse values that would fail later (or mean something else), drop repeated entries."""
        for name in ("methods", "budgets", "splits", "seeds", "filters"):
            values = getattr(self, name)
            if values is not None:
                object.__setattr__(self, name, tuple(dict.fromkeys(values)))  # keeps their order
        if not self.budgets or not self.splits or not self.seeds or not self.filters or self.methods == ():
            raise GraspBenchError("--methods, --T, --split, --seeds and --filter need at least one value each")
        _at_least(1, grasps=self.grasps, T=min(self.budgets), latency_repeats=self.latency_repeats,
                  latency_threads=self.latency_threads, chunk=self.chunk)
        if self.grasps > MAX_SWEEP_GRASPS:
            raise GraspBenchError(f"--grasps must be at most {MAX_SWEEP_GRASPS} (the EMD of a job grows "
                                  f"with its square), got {self.grasps}")
        if self.orientation not in ORIENTATIONS:
            raise GraspBenchError(f"--orientation must be one of {', '.join(ORIENTATIONS)}, "
                                  f"got {self.orientation!r}")
        if self.orientation != "canonical" and any(self.sim.gravity):
            # Mapping the grasps back is exact only when no force of the trial has a world direction.
            raise GraspBenchError(f"--orientation {self.orientation} needs a gravity-free simulator "
                                  f"(gravity is {self.sim.gravity}); use --orientation canonical")
        if self.observation not in OBSERVATIONS:
            raise GraspBenchError(f"--observation must be one of {', '.join(OBSERVATIONS)}, "
                                  f"got {self.observation!r}")
        _at_least(1, views=self.views)
        _at_least(0, seeds=min(self.seeds), latency_warmup=self.latency_warmup)
        if self.objects is not None:
            _at_least(1, objects=self.objects)
        if self.workers is not None:
            _at_least(1, workers=self.workers)
        if self.series is not None and self.checkpoints is not None:
            raise GraspBenchError("--series takes the checkpoints from its run's steps/ folders; leave out "
                                  "--checkpoints")
        if self.series is not None and (self.filters != (NO_FILTER,) or self.observation != "full"):
            raise GraspBenchError("--series sweeps the raw draws on full clouds that the compute curve "
                                  "plots; leave out --filter and --observation partial")
        self._check_filters()

    def _check_filters(self) -> None:
        """Refuse unknown filter names, a bad K or margin, and K x grasps above the --grasps ceiling."""
        _at_least(1, oversample=self.oversample)
        filtered = [f for f in self.filters if parse_filter(f)]
        if filtered:
            self.cloud_filter(filtered[0])  # the margin and the point count
            if self.oversample * self.grasps > MAX_SWEEP_GRASPS:
                raise GraspBenchError(
                    f"--oversample {self.oversample} x --grasps {self.grasps} = {self.oversample * self.grasps} "
                    f"grasps drawn per job, more than the {MAX_SWEEP_GRASPS} --grasps allows; lower either")

    def cloud_filter(self, name: str) -> CloudFilter:
        """The filter `--filter name` runs with this sweep's settings (the simulator's pre-grasp
        offset is the approach it checks); `name` must not be `none`."""
        return CloudFilter(parse_filter(name), self.filter_margin, self.filter_min_points, self.sim.pregrasp_offset)

    def describe(self) -> dict[str, Any]:
        """JSON-ready arguments for the `runs` table."""
        out = asdict(self)
        out["sim"] = self.sim.to_dict()
        return {k: (str(v) if isinstance(v, Path) else v) for k, v in out.items()}


def _at_least(low: int, **values: int) -> None:
    for name, value in values.items():
        if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < low:
            option = "--" + name.replace("_", "-")
            raise GraspBenchError(f"{option} must be an integer >= {low}, got {value!r}")


@dataclass
class _Method:
    """A row of methods the sweep runs: `name` is the row (`graspmf`, or `graspmf@2500` for a
    series), `entry` the registered method that samples it."""

    name: str
    cls: type[GraspSampler]
    entry: registry.MethodEntry
    checkpoint: Path | None
    checkpoint_sha256: str | None
    series: dict[str, Any] | None = None  # a series row's `bench.runner.series.series_record`


def _resolve_methods(config: SweepConfig, skipped: list[str]) -> list[_Method]:
    """The methods to run; without `--methods`, those lacking a checkpoint go to `skipped`."""
    if config.series is not None:
        return _series_methods(config, skipped)
    found, left_out = registry.runnable(config.methods, config.checkpoints)
    skipped += left_out
    if not found:
        raise GraspBenchError("no method to run: none has a checkpoint")
    return [_Method(e.name, cls, e, ckpt, file_sha256(ckpt) if ckpt else None) for e, cls, ckpt in found]


def _series_methods(config: SweepConfig, skipped: list[str]) -> list[_Method]:
    """One row `NAME@STEP` per method and kept step of `config.series`. A method kept at some
    steps but not at another (its training has not reached it yet), or asked for and kept at
    none, goes to `skipped` as the rows it lacks.

    Raises:
        GraspBenchError: a method asked for needs no checkpoint (it has no training to follow),
            or no method is kept anywhere.
    """
    explicit = bool(config.methods) and config.methods != (registry.ALL,)
    asked = [(registry.get(name), registry.load_class(name)) for name in config.methods] if explicit else []
    for entry, cls in asked:
        if not cls.needs_checkpoint:
            raise GraspBenchError(f"--series: {entry.name} needs no checkpoint, so no training run has a series of it")
    found: dict[int, list[tuple]] = {}
    for step, folder in kept_step_folders(config.series):
        candidates = ([(e, cls, registry.find_checkpoint(cls, folder)) for e, cls in asked] if explicit
                      else registry.runnable(config.methods, folder)[0])
        found[step] = [(e, cls, ckpt) for e, cls, ckpt in candidates if ckpt is not None]
    kept = {e.name for rows in found.values() for e, _, _ in rows}
    wanted = list(config.methods) if explicit else sorted(kept)
    rows = []
    for step, at_step in found.items():
        here = {e.name for e, _, _ in at_step}
        skipped += [series_row(name, step) for name in wanted if name not in here]
        rows += [_Method(series_row(e.name, step), cls, e, ckpt, file_sha256(ckpt), series_record(cls, e.name, step, ckpt))
                 for e, cls, ckpt in at_step]
    if not rows:
        raise GraspBenchError(f"--series {config.series}: no kept checkpoint of "
                              f"{', '.join(config.methods) if explicit else 'any method'} there")
    return rows


def _object_digest(path: Path, manifest: Manifest) -> str:
    """sha256 over the grasp file and the mesh it names (both change a job's result)."""
    mesh = read_grasp_file(path, manifest.mesh_root, load_extras=False).mesh_file
    return job_key({"h5": file_sha256(path), "mesh": file_sha256(mesh)})


def _split_files(manifest: Manifest, split: str, limit: int | None) -> list[Path]:
    files = manifest.files(split)
    return files[:limit] if limit is not None else files


def plan_jobs(
    config: SweepConfig, methods: list[_Method], objects: dict[str, list[tuple[str, str]]]
) -> list[JobSpec]:
    """Every (method, T, split, object, seed), T over the budgets plus the method's native T.

    Samplers that declare `ignores_budget` (oracle, prior) run once, at their native budget,
    instead of simulating the same grasps at every T. The orientation enters the key only when
    it is not `canonical`; the device likewise only when it is not the CPU, so GPU jobs never
    mix with CPU ones. Under `observation="partial"` every (method, T, split, object, seed)
    becomes one job per view, keyed with the observation and the view; a full-cloud job is keyed
    with `CLOUD_VERSION`, the seeded surface sample it shows (`bench.core.observation`). Every key
    holds the numerics (`bench.core.numerics.numerics_key`): pinned kernels give one key on every
    CPU, a process without the pin keys its jobs to its own CPU's kernels. Each filter of
    `filters` other than `none` adds a row of jobs named `METHOD+FILTER`, keyed with the filter,
    its settings and K (`bench.runner.filtering`); an unfiltered job's key has no filter entry,
    so it is the key it was before filters existed.

    Args:
        objects: split -> [(object_id, content digest of its grasp file and mesh)].
    """
    jobs = []
    sim_fingerprint = config.sim.fingerprint()
    numerics = numerics_key()
    views: list[int | None] = list(range(config.views)) if config.observation == "partial" else [None]
    filters = {f: None if f == NO_FILTER else {**config.cloud_filter(f).key(), "name": f,
                                                "oversample": config.oversample} for f in config.filters}
    for m, (filter_name, filter_key) in ((m, f) for m in methods for f in filters.items()):
        budgets = {m.cls.native_T} if m.cls.ignores_budget else set(config.budgets) | {m.cls.native_T}
        for T in sorted(budgets):
            for split, members in objects.items():
                for object_id, sha in members:
                    for seed in config.seeds:
                        for view in views:
                            identity = {
                                "method": m.name, "target": m.entry.target, "checkpoint": m.checkpoint_sha256,
                                "T": T, "split": split, "object": object_id, "object_digest": sha,
                                "seed": seed, "grasps": config.grasps, "sim": sim_fingerprint,
                                "numerics": numerics,
                            }  # fmt: skip
                            if config.orientation != "canonical":
                                identity["orientation"] = config.orientation
                            if config.device != "cpu":  # its latency (and float rounding) differ
                                identity["device"] = config.device
                            if view is not None:
                                identity["observation"], identity["view"] = "partial", view
                            else:  # a fresh surface sample per (object, seed)
                                identity["cloud"] = CLOUD_VERSION
                            if filter_key is not None:  # only then: unfiltered keys stay as they were
                                identity["filter"] = filter_key
                            jobs.append(JobSpec(row_name(m.name, filter_name), T, split, object_id, seed,
                                                job_key(identity), config.orientation, view,
                                                None if filter_key is None else filter_name))
    return jobs


def _plan(config: SweepConfig, skipped: list[str]) -> tuple[Manifest, list[_Method], dict[str, list[Path]],
                                                             list[JobSpec]]:
    """The dataset, the methods (appending those without a checkpoint to `skipped`), each
    split's files and every job of a sweep."""
    manifest = load_manifest(config.data)
    methods = _resolve_methods(config, skipped)
    split_files = {s: _split_files(manifest, s, config.objects) for s in config.splits}
    objects = {s: [(p.stem, _object_digest(p, manifest)) for p in files] for s, files in split_files.items()}
    return manifest, methods, split_files, plan_jobs(config, methods, objects)


def planned_jobs(config: SweepConfig) -> list[JobSpec]:
    """The jobs `run_sweep(config)` plans, without running any or opening the store."""
    return _plan(config, [])[3]
