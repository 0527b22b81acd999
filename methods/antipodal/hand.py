"""The open Franka hand as convex parts, and which cloud points it would hit (numpy/scipy only).

Parts from the simulator's own collision meshes (`sim.gripper.gripper_meshes`, full opening),
in the ACRONYM hand frame (origin at the hand base, +z approach, fingers along +-x).
"""

from __future__ import annotations

import functools

import numpy as np
from scipy.spatial import ConvexHull

from grasp_bench.methods.api import GRASP_CENTER_Z, MAX_OPENING, gripper_meshes

__all__ = ["CLEARANCE_M", "DEPTHS_M", "hand_hulls", "collision_counts"]

CLEARANCE_M = 0.006
"""Growth of the hand's hulls (m): the cloud's spacing hides surface between its points. Chosen on
the `train` split: 2 mm gave 81.5 % SR and 4 mm 83.9 % (20 deg cone); 4 mm 87.1 %, 6 mm 88.8 %
(12 deg)."""

DEPTHS_M = GRASP_CENTER_Z + np.array([-0.02, -0.01, 0.0, 0.005])
"""Hand-frame heights z tried for the pair midpoint, deepest first (ACRONYM's centre: 0.10 m;
the fingertips reach 0.112 m)."""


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


def collision_counts(local: np.ndarray, shifts: np.ndarray, clearance: float = CLEARANCE_M) -> np.ndarray:
    """Cloud points inside the open hand, for the hand slid along its approach.

    A point slid along z stays inside a convex part for one interval of slides, so each point
    within a part's x-y bounds costs one pass over the part's faces, whatever the slides.

    Args:
        local: (m, N, 3) cloud points in m hand frames (m).
        shifts: (D,) slides: the points' hand-frame z grows by each (the hand backs off).
    Returns:
        (m, D) int: points inside a part of `hand_hulls`, each grown by `clearance`.
    """
    reach = np.array([shifts.max(), shifts.min()])  # z + shift within the bounds, for some shift
    boxes = []
    for bounds, _ in hand_hulls():
        lo, hi = bounds[0] - clearance, bounds[1] + clearance
        lo[2], hi[2] = lo[2] - reach[0], hi[2] - reach[1]
        boxes.append((lo, hi))
    lo, hi = np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)
    rows, cols = np.nonzero(_in_box(local, lo, hi))  # near the hand at all
    points = local[rows, cols]
    inside = np.zeros((len(points), len(shifts)), dtype=bool)
    for (lo, hi), (_, eq) in zip(boxes, hand_hulls()):
        near = np.flatnonzero(_in_box(points, lo, hi))
        # Face f holds p + s e_z iff A_f p + b_f + A_fz s <= clearance.
        slack = clearance - eq[:, 3] - points[near] @ eq[:, :3].T  # (k, F)
        az = eq[:, 2]
        up, down, flat = az > 1e-12, az < -1e-12, np.abs(az) <= 1e-12
        high = (slack[:, up] / az[up]).min(axis=1, initial=np.inf)
        low = (slack[:, down] / az[down]).max(axis=1, initial=-np.inf)
        level = slack[:, flat].min(axis=1, initial=np.inf) >= 0
        inside[near] |= level[:, None] & (low[:, None] <= shifts) & (shifts <= high[:, None])
    return np.stack([np.bincount(rows, weights=hit, minlength=len(local)) for hit in inside.T], axis=1).astype(np.int64)
