"""The cloud filter's own check: how many grasps known to succeed it would drop, and its cost.

A filter that drops grasps the simulator holds costs success rate where it should buy it, so its
settings are read off the false rejections of the dataset's stored positives (grasps the
simulator holds; `bench.data`), never off a sweep's success rates. Each object is shown as the
sweep shows it: its full surface cloud (`bench.core.observation.surface_observation`, seed 0)
and each of its first single views (`--observation partial`). Under a single view the positives
no view point lies between the fingers of are mostly lost to the `empty` check, so the share of
those the view observed (`bench.data.views.observed_grasps`) is given apart.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from grasp_bench.bench.core.observation import DEFAULT_VIEWS, surface_observation
from grasp_bench.bench.data.acronym import read_grasp_file
from grasp_bench.bench.data.manifest import load_manifest
from grasp_bench.bench.runner import metrics
from grasp_bench.bench.runner.objects import load_bench_object
from grasp_bench.sim.cloud_filter import DEFAULT_MARGIN_M, DEFAULT_MIN_POINTS, CloudFilter

__all__ = ["MARGINS_MM", "MIN_POINTS", "FilterCheck", "filter_check", "filter_cost_ms"]

MARGINS_MM = (0.0, 0.5, 1.0, 1.5, 2.0, 4.0, 6.0)
MIN_POINTS = (1, 2, 5, 10)
_COST_GRASPS = 400


@dataclass
class FilterCheck:
    """What `filter_check` measured.

    Attributes:
        margins: one row per (observation, margin_mm): `positives` counted, and the percentage
            of them each check drops (`collision_pct`, `empty_pct` at the default
            `min_points`, `cloud_pct` both); observation is `full`, `partial` (every positive,
            each view) or `partial-observed` (the positives each view observed).
        min_points: one row per (observation, min_points): `empty_pct` alone.
        objects: how many objects were read.
    """

    margins: pd.DataFrame
    min_points: pd.DataFrame
    objects: int


def _clouds(obj, views: int) -> list[tuple[str, np.ndarray, np.ndarray]]:  # noqa: ANN001
    """(observation, (N, 3) cloud, (p,) bool: positives it counts) as the sweep shows them."""
    everyone = np.ones(len(obj.positives), dtype=bool)
    full = surface_observation(obj.observation, obj.sim_object.trimesh(), 0).cloud
    out = [("full", full, everyone)]
    stored = obj.views if obj.views is not None else np.zeros((0, 0, 3))
    for v in range(min(views, len(stored))):
        if not np.any(stored[v]):  # a view that saw nothing
            continue
        out.append(("partial", stored[v], everyone))
        if obj.observed is not None:
            out.append(("partial-observed", stored[v], obj.observed[v]))
    return out


def filter_check(data: Path | None = None, splits: Sequence[str] = ("train",),
                 margins_mm: Sequence[float] = MARGINS_MM, min_points: Sequence[int] = MIN_POINTS,
                 views: int = DEFAULT_VIEWS, objects: int | None = None) -> FilterCheck:
    """False rejections of every stored positive of `splits` (first `objects` of each, None: all)."""
    manifest = load_manifest(data)
    counts: dict[tuple[str, float], np.ndarray] = {}  # (observation, margin) -> [n, collision, empty, both]
    empties: dict[tuple[str, int], np.ndarray] = {}  # (observation, min points) -> [n, empty]
    read = 0
    for split in splits:
        files = manifest.files(split)
        for path in files[:objects] if objects is not None else files:
            obj = load_bench_object(read_grasp_file(path, manifest.mesh_root), split)
            read += 1
            if not len(obj.positives):
                continue
            for observation, cloud, counted in _clouds(obj, views):
                poses = obj.positives[counted]
                empty = {m: CloudFilter(("empty",), min_points=m).rejections(poses, cloud)["empty"]
                         for m in {*min_points, DEFAULT_MIN_POINTS}}
                for m in min_points:
                    row = empties.setdefault((observation, m), np.zeros(2))
                    row += (len(poses), empty[m].sum())
                for mm in margins_mm:
                    hit = CloudFilter(("collision",), margin=mm / 1e3).rejections(poses, cloud)["collision"]
                    row = counts.setdefault((observation, mm), np.zeros(4))
                    row += (len(poses), hit.sum(), empty[DEFAULT_MIN_POINTS].sum(),
                            (hit | empty[DEFAULT_MIN_POINTS]).sum())
    margins = pd.DataFrame(
        [{"observation": o, "margin_mm": mm, "positives": int(c[0]), "collision_pct": 100 * c[1] / c[0],
          "empty_pct": 100 * c[2] / c[0], "cloud_pct": 100 * c[3] / c[0]}
         for (o, mm), c in counts.items() if c[0] > 0],
        columns=["observation", "margin_mm", "positives", "collision_pct", "empty_pct", "cloud_pct"])  # fmt: skip
    mins = pd.DataFrame(
        [{"observation": o, "min_points": m, "positives": int(c[0]), "empty_pct": 100 * c[1] / c[0]}
         for (o, m), c in empties.items() if c[0] > 0],
        columns=["observation", "min_points", "positives", "empty_pct"])  # fmt: skip
    return FilterCheck(margins.round(2), mins.round(2), read)


def filter_cost_ms(data: Path | None = None, split: str = "train", grasps: int = _COST_GRASPS,
                   margin: float = DEFAULT_MARGIN_M, repeats: int = 20) -> metrics.LatencyStats:
    """Wall clock of the `cloud` filter (both checks) on `grasps` poses (the first object's
    positives, repeated as needed) against its full 1024-point surface cloud, after warm-up."""
    manifest = load_manifest(data)
    obj = load_bench_object(read_grasp_file(manifest.files(split)[0], manifest.mesh_root), split)
    cloud = surface_observation(obj.observation, obj.sim_object.trimesh(), 0).cloud
    poses = obj.positives[np.arange(grasps) % len(obj.positives)]
    check = CloudFilter(margin=margin)
    return metrics.measure_latency(lambda: check.keep(poses, cloud), warmup=3, repeats=repeats)
