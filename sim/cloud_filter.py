"""The open Franka hand against a point cloud: which grasps an observed cloud rules out (no physics).

A deployed pipeline never executes a sampler's raw draws: it drops the grasps whose open gripper
would run into the points it sees, and those with nothing between the fingers. `CloudFilter`
does both from the cloud alone (never the mesh), with the simulator's own hand:

* `collision`: a cloud point within `margin` of the open hand (palm and both fingers at the
  pre-grasp width, `MAX_OPENING`) anywhere along the approach, from the pre-grasp pose
  (backed off `approach` along -z, `SimConfig.pregrasp_offset`) to the grasp;
* `empty`: fewer than `min_points` cloud points in the closing region, the box the pads sweep
  while closing (`sim.gripper.closing_region`).

The hand's parts are the simulator's collision meshes (`sim.gripper.gripper_meshes`) as convex
hulls, in the ACRONYM hand frame (origin at the hand base, +z approach, fingers along +-x).
`hand_hulls` and `collision_counts` are also the `antipodal` method's open-hand check. The
filters' names and defaults live in `bench.core.filter_settings` (re-exported here), which the
command line reads without loading the simulator. Numpy and scipy only.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull

from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.core.filter_settings import (
    CHECKS,
    DEFAULT_MARGIN_M,
    DEFAULT_MIN_POINTS,
    FILTERS,
    NO_FILTER,
    parse_filter,
)
from grasp_bench.sim.config import SimConfig
from grasp_bench.sim.gripper import MAX_OPENING, closing_region, gripper_meshes

__all__ = ["CHECKS", "FILTERS", "NO_FILTER", "DEFAULT_MARGIN_M", "DEFAULT_MIN_POINTS", "FILTER_VERSION",
           "CloudFilter", "parse_filter", "hand_hulls", "collision_counts", "path_collisions",
           "closing_counts"]

FILTER_VERSION = "cloud-filter/v1"  # enters filtered job keys: bump when a verdict changes
_CHUNK_POINTS = 1 << 19  # grasps x cloud points per batch (about 12 MB of float64 hand-frame points)


@functools.cache
def hand_hulls() -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    """The open hand as convex parts in the ACRONYM hand frame: per part (bounds (2, 3)
    [min, max] in m, halfspaces (F, 4): inside iff A p + b <= 0 for every row).

    The fingers are their meshes' convex hulls (32 faces each). The palm is its y-z profile's
    hull extruded over its x extent: 22 faces instead of its 3-D hull's 200, five times faster,
    and as tight where objects meet it (it flags 0.7 % of the `train` split's ground-truth
    positives, the 3-D hull none, the bounding box 22 %).
    """
    parts = gripper_meshes(MAX_OPENING)
    palm = parts["palm"].vertices
    profile = ConvexHull(palm[:, 1:]).equations  # (F, 3): n_y y + n_z z + b <= 0
    palm_eq = np.vstack([np.insert(profile, 0, 0.0, axis=1),
                         [[1.0, 0.0, 0.0, -palm[:, 0].max()], [-1.0, 0.0, 0.0, palm[:, 0].min()]]])  # fmt: skip
    out = [(np.stack([palm.min(axis=0), palm.max(axis=0)]), palm_eq)]
    for key in ("left_finger", "right_finger"):
        v = parts[key].vertices
        out.append((np.stack([v.min(axis=0), v.max(axis=0)]), ConvexHull(v).equations))
    return tuple(out)


def _in_box(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(..., 3) -> (...) bool: lo <= p <= hi (one axis at a time: no (..., 3) temporaries)."""
    inside = (points[..., 0] >= lo[0]) & (points[..., 0] <= hi[0])
    for k in (1, 2):
        inside &= (points[..., k] >= lo[k]) & (points[..., k] <= hi[k])
    return inside


def _slide_intervals(local: np.ndarray, smin: float, smax: float,
                     clearance: float) -> tuple[np.ndarray, int, list[tuple[np.ndarray, ...]]]:
    """Per cloud point near the hand, the slides s for which it lies inside each grown part.

    A point slid along z stays inside a convex part for one interval of slides, so each point
    within a part's x-y bounds costs one pass over the part's faces, whatever the slides.

    Args:
        local: (m, N, 3) cloud points in m hand frames (m).
        smin, smax: the slides of interest (the points' hand-frame z grows by s).
    Returns:
        rows (k,): the hand of each of the k points near it; k; and per part of `hand_hulls`
        (near (j,) indices into the k points, low (j,), high (j,), level (j,) bool): point
        near[i] is inside the part grown by `clearance` at slide s iff level[i] and
        low[i] <= s <= high[i].
    """
    boxes = []
    for bounds, _ in hand_hulls():
        lo, hi = bounds[0] - clearance, bounds[1] + clearance
        lo[2], hi[2] = lo[2] - smax, hi[2] - smin  # z + s within the bounds, for some s
        boxes.append((lo, hi))
    lo, hi = np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)
    rows, cols = np.nonzero(_in_box(local, lo, hi))  # near the hand at all
    points = local[rows, cols]
    parts = []
    for (lo, hi), (_, eq) in zip(boxes, hand_hulls()):
        near = np.flatnonzero(_in_box(points, lo, hi))
        # Face f holds p + s e_z iff A_f p + b_f + A_fz s <= clearance.
        slack = clearance - eq[:, 3] - points[near] @ eq[:, :3].T  # (j, F)
        az = eq[:, 2]
        up, down, flat = az > 1e-12, az < -1e-12, np.abs(az) <= 1e-12
        high = (slack[:, up] / az[up]).min(axis=1, initial=np.inf)
        low = (slack[:, down] / az[down]).max(axis=1, initial=-np.inf)
        level = slack[:, flat].min(axis=1, initial=np.inf) >= 0
        parts.append((near, low, high, level))
    return rows, len(points), parts


def collision_counts(local: np.ndarray, shifts: np.ndarray, clearance: float) -> np.ndarray:
    """Cloud points inside the open hand, for the hand slid along its approach.

    Args:
        local: (m, N, 3) cloud points in m hand frames (m).
        shifts: (D,) slides: the points' hand-frame z grows by each (the hand backs off).
        clearance: growth of every part of `hand_hulls` (m).
    Returns:
        (m, D) int: points inside a grown part of `hand_hulls`, at each slide.
    """
    rows, k, parts = _slide_intervals(local, shifts.min(), shifts.max(), clearance)
    inside = np.zeros((k, len(shifts)), dtype=bool)
    for near, low, high, level in parts:
        inside[near] |= level[:, None] & (low[:, None] <= shifts) & (shifts <= high[:, None])
    return np.stack([np.bincount(rows, weights=hit, minlength=len(local)) for hit in inside.T], axis=1).astype(np.int64)


def path_collisions(local: np.ndarray, reach: float, clearance: float) -> np.ndarray:
    """Cloud points the open hand meets anywhere on its approach: slid back by any s in
    [0, reach] (the pre-grasp pose is s = reach, the grasp s = 0), every part grown by `clearance`.

    Args:
        local: (m, N, 3) cloud points in m hand frames (m).
    Returns:
        (m,) int: points inside a grown part for some slide of the path.
    """
    rows, k, parts = _slide_intervals(local, 0.0, reach, clearance)
    inside = np.zeros(k, dtype=bool)
    for near, low, high, level in parts:  # the interval [low, high] meets [0, reach]
        inside[near] |= level & (low <= reach) & (high >= 0.0) & (low <= high)
    return np.bincount(rows[inside], minlength=len(local)).astype(np.int64)


def closing_counts(local: np.ndarray) -> np.ndarray:
    """(m, N, 3) cloud points in m hand frames -> (m,) int: points in the closing region of the
    hand open at `MAX_OPENING` (the box its pads sweep, `sim.gripper.closing_region`)."""
    extents, centre = closing_region(MAX_OPENING)
    return _in_box(local, centre - extents / 2, centre + extents / 2).sum(axis=1)


@dataclass(frozen=True)
class CloudFilter:
    """Drops grasps that the observed cloud rules out (module docstring).

    Attributes:
        checks: which of `CHECKS` run.
        margin: growth of the hand's hulls for `collision` (m): every face pushed out by it, so
            each point within `margin` of the hand is caught (and a little more at its edges).
        min_points: fewest closing-region points `empty` lets through.
        approach: length of the approach path checked behind the grasp (m).
    """

    checks: tuple[str, ...] = CHECKS
    margin: float = DEFAULT_MARGIN_M
    min_points: int = DEFAULT_MIN_POINTS
    approach: float = SimConfig.pregrasp_offset

    def __post_init__(self) -> None:
        unknown = set(self.checks) - set(CHECKS)
        if unknown or not self.checks:
            raise GraspBenchError(f"filter checks must be some of {', '.join(CHECKS)}, got {self.checks}")
        if not (np.isfinite(self.margin) and self.margin >= 0 and np.isfinite(self.approach) and self.approach >= 0):
            raise GraspBenchError(f"filter margin and approach must be >= 0 m, got {self.margin}, {self.approach}")
        if isinstance(self.min_points, bool) or not isinstance(self.min_points, int) or self.min_points < 1:
            raise GraspBenchError(f"filter min_points must be an integer >= 1, got {self.min_points!r}")
        object.__setattr__(self, "checks", tuple(c for c in CHECKS if c in self.checks))  # one order

    def key(self) -> dict[str, object]:
        """What changes the filter's verdicts, for a job key (JSON-ready; lengths to the nanometre,
        so that a margin given in mm and one given in m key alike)."""
        return {"version": FILTER_VERSION, "checks": list(self.checks), "margin": round(float(self.margin), 9),
                "min_points": int(self.min_points), "approach": round(float(self.approach), 9)}

    def rejections(self, poses: np.ndarray, cloud: np.ndarray) -> dict[str, np.ndarray]:
        """Each check's verdict on each grasp.

        Args:
            poses: (n, 4, 4) grasps in the cloud's frame (ACRONYM hand frame per grasp).
            cloud: (N, 3) the observed points (m).
        Returns:
            check -> (n,) bool, True where that check rejects the grasp. A pose with a
            non-finite entry is rejected by every check (no hand can be placed there).
        """
        poses, cloud = np.asarray(poses, dtype=np.float64), np.asarray(cloud, dtype=np.float64)
        finite = np.isfinite(poses).all(axis=(1, 2))
        out = {c: ~finite for c in self.checks}
        step = max(1, _CHUNK_POINTS // max(len(cloud), 1))
        for start in range(0, len(poses), step):
            idx = np.flatnonzero(finite[start : start + step]) + start
            if not len(idx):
                continue
            # R^T (p - t) for every grasp and point, as row vectors times R: (c, N, 3)
            local = np.matmul(cloud[None] - poses[idx, None, :3, 3], poses[idx, :3, :3])
            if "collision" in out:
                out["collision"][idx] = path_collisions(local, self.approach, self.margin) > 0
            if "empty" in out:
                out["empty"][idx] = closing_counts(local) < self.min_points
        return out

    def keep(self, poses: np.ndarray, cloud: np.ndarray) -> np.ndarray:
        """(n, 4, 4) grasps, (N, 3) cloud -> (n,) bool: the grasps no check rejects."""
        rejected = self.rejections(poses, cloud)
        return ~np.logical_or.reduce(list(rejected.values()))
