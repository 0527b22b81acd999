"""`antipodal`: grasps from the point cloud's geometry alone (no network, no training).

What learning buys over geometry: surface normals by PCA over each point's k nearest neighbours,
oriented away from the centroid; antipodal pairs (the two points within the hand's opening, each
normal inside a friction cone around the pair axis, pointing away from the other point); for
each drawn pair, an approach direction uniform around the pair axis (the closing axis, hand +x;
the approach, hand +z, perpendicular to it) and the hand slid along the approach so the pads'
closing line passes through the pair midpoint, as deep as an open-hand collision check allows.

The collision model is three boxes in the hand frame, the bounding boxes of the palm and of the
two fingers at full opening (`sim.gripper.gripper_meshes`), grown by `CLEARANCE_M` because the
cloud is sparse (1024 points: about 5 mm apart on a 10 cm object). A cloud point inside a box
is a collision.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from grasp_bench.bench.interface import GraspSampler, ObjectObservation
from grasp_bench.sim.gripper import GRASP_CENTER_Z, MAX_OPENING, gripper_meshes

__all__ = ["AntipodalSampler", "AntipodalEncoding", "estimate_normals", "hand_boxes", "collision_counts"]

NEIGHBOURS = 16
"""k of the PCA normal estimate (points, the point itself included)."""

FRICTION_DEG = 20.0
"""Half-angle of the friction cone each contact normal must lie in around the pair axis (deg);
tan(20 deg) = 0.36, below the simulator's finger friction, so a pair in the cone holds."""

CLEARANCE_M = 0.004
"""Growth of the hand's boxes (m): the cloud's spacing hides surface between its points."""

MIN_WIDTH_M = 0.002
"""Shortest pair (m): closer points are neighbours on one surface, not two sides."""

DEPTHS_M = GRASP_CENTER_Z + np.array([-0.02, -0.01, 0.0, 0.005])
"""Hand-frame heights tried for the pair midpoint, deepest first (ACRONYM's centre: 0.10 m);
the fingertips reach 0.112 m."""

FALLBACK_PAIRS = 64
"""Pairs kept when no pair passes the cone test: the most nearly antipodal ones."""

_ROUNDS = 4  # candidate draws of 2n (at least 64) before settling for fewer valid grasps


@functools.cache
def hand_boxes(clearance: float = CLEARANCE_M) -> np.ndarray:
    """(3, 2, 3) [box][min, max][xyz]: palm and finger bounding boxes of the open hand in the
    ACRONYM hand frame (m), grown by `clearance`."""
    meshes = gripper_meshes(MAX_OPENING)
    bounds = np.stack([meshes[k].bounds for k in ("palm", "left_finger", "right_finger")])
    return bounds + np.array([-clearance, clearance])[None, :, None]


def collision_counts(local: np.ndarray, depths: np.ndarray, clearance: float = CLEARANCE_M) -> np.ndarray:
    """Cloud points inside the open hand's boxes, for the hand slid along its approach.

    Args:
        local: (m, N, 3) cloud points in m hand-aligned frames centred on the pair midpoints.
        depths: (D,) hand-frame heights z of the midpoint (the hand origin at midpoint - z * approach).
    Returns:
        (m, D) int: points inside any box of `hand_boxes(clearance)`.
    """
    boxes = hand_boxes(clearance).astype(np.float32)
    local = local.astype(np.float32)
    x, y, z = local[..., 0], local[..., 1], local[..., 2]
    in_xy = [(x >= lo[0]) & (x <= hi[0]) & (y >= lo[1]) & (y <= hi[1]) for lo, hi in boxes]
    counts = np.empty((len(local), len(depths)), dtype=np.int64)
    for j, d in enumerate(depths.astype(np.float32)):
        inside = np.zeros(x.shape, dtype=bool)
        for (lo, hi), xy in zip(boxes, in_xy):
            inside |= xy & (z >= lo[2] - d) & (z <= hi[2] - d)
        counts[:, j] = inside.sum(axis=1)
    return counts


def estimate_normals(cloud: np.ndarray, k: int = NEIGHBOURS) -> np.ndarray:
    """(N, 3) unit normals: the least-variance direction of each point's k nearest neighbours,
    oriented away from the cloud's centroid (right for convex parts; concave ones, such as a
    bowl's inside, get the outside's orientation)."""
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
        midpoints: (P, 3) pair midpoints; axes: (P, 3) unit pair axes (the closing axis).
        antipodal: whether the pairs passed the cone test (False: the fallback's best pairs).
    """

    cloud: np.ndarray
    midpoints: np.ndarray
    axes: np.ndarray
    antipodal: bool


def _pairs(cloud: np.ndarray, normals: np.ndarray, friction_deg: float) -> tuple[np.ndarray, np.ndarray, bool]:
    """Pairs within the opening: (midpoints (P, 3), axes (P, 3), passed the cone test).

    Both normals within `friction_deg` of the axis implies they are within twice that of
    opposite, a cheap first filter of the (often 10^5) pairs within reach.
    """
    pairs = cKDTree(cloud).query_pairs(MAX_OPENING, output_type="ndarray")
    if len(pairs) == 0:  # a single point, or points too far apart: close along the minor axis
        _, vectors = np.linalg.eigh(np.cov(cloud.T) if len(cloud) > 1 else np.eye(3))
        return cloud.mean(axis=0, keepdims=True), vectors[None, :, 0], False
    cos = np.cos(np.radians(friction_deg))
    opposed = np.einsum("ni,ni->n", normals[pairs[:, 0]], normals[pairs[:, 1]]) <= -np.cos(np.radians(2 * friction_deg))
    candidates = pairs[opposed] if opposed.any() else pairs
    a, b = cloud[candidates[:, 0]], cloud[candidates[:, 1]]
    width = np.linalg.norm(b - a, axis=1)
    axis = (b - a) / np.maximum(width, 1e-12)[:, None]
    # Outward normals: a's points away from b (-axis), b's away from a (+axis).
    score = np.minimum(-np.einsum("ni,ni->n", normals[candidates[:, 0]], axis),
                       np.einsum("ni,ni->n", normals[candidates[:, 1]], axis))  # fmt: skip
    score[width <= MIN_WIDTH_M] = -np.inf
    good = np.flatnonzero(score >= cos)
    antipodal = len(good) > 0
    if not antipodal:
        good = np.argsort(-score, kind="stable")[:FALLBACK_PAIRS]
    return 0.5 * (a + b)[good], axis[good], antipodal


def _rotations(axes: np.ndarray, angle: np.ndarray, flip: np.ndarray) -> np.ndarray:
    """(m, 3, 3) hand rotations with +x = +-axis and +z at `angle` around it."""
    x = axes * np.where(flip, -1.0, 1.0)[:, None]
    helper = np.where((np.abs(x[:, 0]) < 0.9)[:, None], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    u = np.cross(x, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(x, u)
    z = np.cos(angle)[:, None] * u + np.sin(angle)[:, None] * v
    return np.stack([x, np.cross(z, x), z], axis=-1)


class AntipodalSampler(GraspSampler):
    """Antipodal pairs of the cloud, random approaches around their axes, an open-hand check.

    Flags: not a reference (`is_reference = False`): it is a method that sees only the cloud,
    as the learned ones do, so the reports rank it in the main table among them and put it on
    the SR-vs-latency Pareto frontier, where its latency is the cost of the geometry; the
    reference rows (oracle: ground truth, prior: the flows' source) are bounds, which it is not.
    It `ignores_budget`: no steps, the same grasps at every T, so the sweep runs it once, at
    native T = 1, and the budget plots draw it as a level.

    Sampling: rounds of 2n (at least 64) candidates, each a uniform pair, a uniform approach
    angle, a random sign of the closing axis, placed at the deepest `DEPTHS_M` with no cloud
    point in the hand's boxes. Fewer than n valid after `_ROUNDS` rounds: the valid ones are
    resampled with replacement. None (e.g. a cloud too wide to grasp anywhere): the n candidates
    with the fewest points in the hand, at their least-colliding depth.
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
        midpoints, axes, antipodal = _pairs(cloud, estimate_normals(cloud), self.friction_deg)
        return AntipodalEncoding(cloud, midpoints, axes, antipodal)

    def _candidates(self, enc: AntipodalEncoding, m: int, rng: np.random.Generator):
        """m random candidates: (poses (m, 4, 4) at their best depth, collision counts (m,))."""
        pick = rng.integers(0, len(enc.midpoints), size=m)
        R = _rotations(enc.axes[pick], rng.uniform(0.0, 2.0 * np.pi, m), rng.random(m) < 0.5)
        counts = collision_counts((enc.cloud[None] - enc.midpoints[pick, None]) @ R, DEPTHS_M, self.clearance)
        best = np.where((counts == 0).any(axis=1), np.argmax(counts == 0, axis=1), np.argmin(counts, axis=1))
        poses = np.tile(np.eye(4), (m, 1, 1))
        poses[:, :3, :3] = R
        poses[:, :3, 3] = enc.midpoints[pick] - DEPTHS_M[best][:, None] * R[:, :, 2]
        return poses, counts[np.arange(m), best]

    def _sample(self, encoding: AntipodalEncoding, n: int, T: int, seed: int) -> np.ndarray:
        rng = np.random.default_rng(seed)
        m = max(2 * n, 64)
        valid, drawn = [], []
        for _ in range(_ROUNDS):
            poses, counts = self._candidates(encoding, m, rng)
            valid.append(poses[counts == 0])
            drawn.append((poses, counts))
            if sum(len(v) for v in valid) >= n:
                break
        valid = np.concatenate(valid)
        if len(valid) >= n:
            return valid[:n]
        if len(valid):
            return valid[rng.integers(0, len(valid), size=n)]
        poses = np.concatenate([p for p, _ in drawn])
        counts = np.concatenate([c for _, c in drawn])
        return poses[np.argsort(counts, kind="stable")[:n]]
