"""`antipodal`: grasps from the point cloud's geometry alone (no network, no training).

What learning buys over geometry: surface normals by PCA over each point's k nearest neighbours;
antipodal pairs, two points within the hand's opening whose normals both lie in a friction cone
around the pair axis; for each drawn pair, the closing axis (hand +x) along the pair, the
approach (hand +z) at a uniform angle around it, and the hand slid along the approach so the
pads' closing line passes through the pair midpoint, as deep as an open-hand check allows.

The open-hand check is the simulator's own hand (`sim.gripper.gripper_meshes` at full opening):
a cloud point inside the convex hull of the palm or of a finger, grown by `CLEARANCE_M`, is a
collision. The clearance stands for the surface between the cloud's points (1024 of them: about
5 mm apart on a 10 cm object). The pose construction is the dataset's (`bench.data.antipodal.
chord_grasps`, the ACRONYM-style sampler that labelled the embedded data on the meshes), so this
method is that generator run on the cloud instead of the mesh.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import ConvexHull, cKDTree

from grasp_bench.bench.data.antipodal import chord_grasps
from grasp_bench.bench.interface import GraspSampler, ObjectObservation
from grasp_bench.sim.gripper import GRASP_CENTER_Z, MAX_OPENING, gripper_meshes

__all__ = ["AntipodalSampler", "AntipodalEncoding", "estimate_normals", "hand_hulls", "collision_counts"]

NEIGHBOURS = 16
"""k of the PCA normal estimate (points, the point itself included)."""

FRICTION_DEG = 20.0
"""Half-angle of the cone around the pair axis each contact normal must lie in (deg)."""

CLEARANCE_M = 0.004
"""Growth of the hand's hulls (m): the cloud's spacing hides surface between its points."""

MIN_WIDTH_M = 0.002
"""Shortest pair (m): closer points are neighbours on one surface, not two sides."""

DEPTHS_M = GRASP_CENTER_Z + np.array([-0.02, -0.01, 0.0, 0.005])
"""Hand-frame heights z tried for the pair midpoint, deepest first (ACRONYM's centre: 0.10 m;
the fingertips reach 0.112 m)."""

FINGER_LINE_M = 0.006
"""Radius around the closing line within which a cloud point is inside an open finger at any
approach angle and depth (the finger is 21 mm wide and reaches 7 mm past the deepest midpoint)."""

FALLBACK_PAIRS = 64
"""Pairs kept when none passes the cone test: the most nearly antipodal ones."""

_ROUNDS = 4  # candidate draws of 2n (at least 64) before settling for fewer valid grasps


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


def estimate_normals(cloud: np.ndarray, k: int = NEIGHBOURS) -> np.ndarray:
    """(N, 3) unit normals: the least-variance direction of each point's k nearest neighbours,
    oriented away from the cloud's centroid (right on convex parts, not inside a bowl: the cone
    test therefore reads the normals' lines, not their signs)."""
    cloud = np.asarray(cloud, dtype=np.float64)
    k = min(k, len(cloud))
    _, index = cKDTree(cloud).query(cloud, k=k)
    neighbours = cloud[index.reshape(len(cloud), k)]
    centred = neighbours - neighbours.mean(axis=1, keepdims=True)
    _, vectors = np.linalg.eigh(np.einsum("nki,nkj->nij", centred, centred))
    normals = vectors[:, :, 0]  # eigh sorts ascending: the first is the least variance
    outward = np.einsum("ni,ni->n", normals, cloud - cloud.mean(axis=0))
    return normals * np.where(outward < 0, -1.0, 1.0)[:, None]


@dataclass(frozen=True)
class AntipodalEncoding:
    """What `encode` finds once per object.

    Attributes:
        cloud: (N, 3) float64 points, object frame (m).
        a, b: (P, 3) the two ends of each pair.
        antipodal: whether the pairs passed the cone test (False: the fallback's best pairs).
    """

    cloud: np.ndarray
    a: np.ndarray
    b: np.ndarray
    antipodal: bool


def _fingers_clear(tree: cKDTree, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(P,) bool: no cloud point within `FINGER_LINE_M` of the closing line where the open
    fingers sit (beyond both ends, 40-66 mm from the midpoint): a pair failing this collides
    at every approach angle and depth, so it is dropped before any is drawn (e.g. a mug's
    inner-wall pairs, whose outer walls are where the fingers would be)."""
    if len(a) == 0:
        return np.zeros(0, dtype=bool)
    bounds = hand_hulls()[1][0]  # the left finger's x extent, at +x
    reach = np.linspace(bounds[0, 0], bounds[1, 0], 3)
    axis = (b - a) / np.linalg.norm(b - a, axis=1, keepdims=True)
    mid = 0.5 * (a + b)
    probes = mid[:, None, None] + np.array([-1.0, 1.0])[:, None, None] * reach[:, None] * axis[:, None, None]
    distance, _ = tree.query(probes.reshape(-1, 3), distance_upper_bound=FINGER_LINE_M)
    return np.isinf(distance).reshape(len(a), -1).all(axis=1)


def antipodal_pairs(cloud: np.ndarray, normals: np.ndarray,
                    friction_deg: float = FRICTION_DEG) -> tuple[np.ndarray, np.ndarray, bool]:  # fmt: skip
    """Pairs within the opening whose normals' lines both lie within `friction_deg` of the pair
    axis: (a (P, 3), b (P, 3), True). None pass: the `FALLBACK_PAIRS` nearest to passing and
    False; no two points within reach: the centroid's chord along the cloud's thinnest axis.

    Signs are not read: an outward normal inside a cavity is unknowable from the centroid, and
    the rim of a bowl (outer wall against inner wall) is where it is grasped.
    """
    tree = cKDTree(cloud)
    pairs = tree.query_pairs(MAX_OPENING, output_type="ndarray")
    if len(pairs) == 0:
        _, vectors = np.linalg.eigh(np.cov(cloud.T) if len(cloud) > 1 else np.eye(3))
        centre, half = cloud.mean(axis=0), 0.25 * MAX_OPENING * vectors[:, 0]
        return (centre - half)[None], (centre + half)[None], False
    # Both lines within the cone of the axis implies them within twice its angle of each other:
    # a cheap first filter of the (often 10^5) pairs within reach.
    parallel = np.abs(np.einsum("ni,ni->n", normals[pairs[:, 0]], normals[pairs[:, 1]]))
    close = parallel >= np.cos(np.radians(2.0 * friction_deg))
    pairs = pairs[close] if close.any() else pairs
    a, b = cloud[pairs[:, 0]], cloud[pairs[:, 1]]
    width = np.linalg.norm(b - a, axis=1)
    axis = (b - a) / np.maximum(width, 1e-12)[:, None]
    score = np.minimum(np.abs(np.einsum("ni,ni->n", normals[pairs[:, 0]], axis)),
                       np.abs(np.einsum("ni,ni->n", normals[pairs[:, 1]], axis)))  # fmt: skip
    score[width <= MIN_WIDTH_M] = -np.inf
    good = np.flatnonzero(score >= np.cos(np.radians(friction_deg)))
    good = good[_fingers_clear(tree, a[good], b[good])]
    if len(good):
        return a[good], b[good], True
    best = np.argsort(-score, kind="stable")[:FALLBACK_PAIRS]
    return a[best], b[best], False


class AntipodalSampler(GraspSampler):
    """Antipodal pairs of the cloud, random approaches around their axes, an open-hand check.

    Flags: not a reference (`is_reference = False`). It sees only the cloud, as the learned
    methods do, so the reports rank it among them in the main table and let it onto the
    SR-vs-latency Pareto frontier, where its latency is the cost of the geometry; the reference
    rows are bounds (oracle: ground truth; prior: the flows' source), which it is not. It
    `ignores_budget`: no steps, the same grasps at every T, so the sweep runs it once, at
    native T = 1, and the budget plots draw it as a level.

    Sampling: rounds of 2n (at least 64) candidates, each a uniform pair with its ends in random
    order (the sign of the closing axis), a uniform approach angle, placed at the deepest
    `DEPTHS_M` with no cloud point in the hand. Fewer than n valid after `_ROUNDS` rounds: the
    valid ones are resampled with replacement. None (e.g. a cloud too wide to grasp anywhere):
    the n candidates with the fewest points in the hand, each at its least-colliding depth.
    """

    name = "antipodal"
    description = "geometry: antipodal point pairs of the cloud, open-hand collision check (no network)"
    native_T = 1
    nfe_per_step = 0
    needs_checkpoint = False
    is_reference = False  # a contender that uses the cloud alone, not a bound
    ignores_budget = True  # no steps: the same grasps at every T

    def __init__(self, friction_deg: float = FRICTION_DEG, clearance: float = CLEARANCE_M) -> None:
        super().__init__()
        self.friction_deg = friction_deg
        self.clearance = clearance

    @classmethod
    def load(cls, checkpoint: Path | None = None, device: str = "cpu") -> AntipodalSampler:
        return cls()

    def encode(self, observation: ObjectObservation) -> AntipodalEncoding:
        cloud = observation.cloud.astype(np.float64)
        a, b, antipodal = antipodal_pairs(cloud, estimate_normals(cloud), self.friction_deg)
        return AntipodalEncoding(cloud, a, b, antipodal)

    def _candidates(self, enc: AntipodalEncoding, m: int, rng: np.random.Generator):
        """m random candidates: (poses (m, 4, 4) at their best depth, points in the hand (m,))."""
        pick = rng.integers(0, len(enc.a), size=m)
        swap = (rng.random(m) < 0.5)[:, None]
        a, b = np.where(swap, enc.b[pick], enc.a[pick]), np.where(swap, enc.a[pick], enc.b[pick])
        poses = chord_grasps(a, b, 1, rng)  # midpoint at GRASP_CENTER_Z along +z
        local = (enc.cloud[None] - poses[:, None, :3, 3]) @ poses[:, :3, :3]
        shifts = DEPTHS_M - GRASP_CENTER_Z
        counts = collision_counts(local, shifts, self.clearance)
        free = counts == 0
        best = np.where(free.any(axis=1), np.argmax(free, axis=1), np.argmin(counts, axis=1))
        poses[:, :3, 3] -= shifts[best][:, None] * poses[:, :3, 2]
        return poses, counts[np.arange(m), best]

    def _sample(self, encoding: AntipodalEncoding, n: int, T: int, seed: int) -> np.ndarray:
        rng = np.random.default_rng(seed)
        m = max(2 * n, 64)
        drawn, n_valid = [], 0
        for _ in range(_ROUNDS):
            drawn.append(self._candidates(encoding, m, rng))
            n_valid += int((drawn[-1][1] == 0).sum())
            if n_valid >= n:
                break
        poses = np.concatenate([p for p, _ in drawn])
        counts = np.concatenate([c for _, c in drawn])
        valid = poses[counts == 0]
        if len(valid) >= n:
            return valid[:n]
        if len(valid):
            return valid[rng.integers(0, len(valid), size=n)]
        return poses[np.argsort(counts, kind="stable")[:n]]
