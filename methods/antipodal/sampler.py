"""The `antipodal` sampler: pairs from `geometry`, poses from the dataset's `chord_grasps`,
checked with `hand`."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from grasp_bench.methods.api import GRASP_CENTER_Z, GraspSampler, ObjectObservation, chord_grasps
from grasp_bench.methods.antipodal.geometry import FRICTION_DEG, antipodal_pairs, estimate_normals
from grasp_bench.methods.antipodal.hand import CLEARANCE_M, DEPTHS_M, collision_counts

__all__ = ["AntipodalEncoding", "AntipodalSampler"]

_ROUNDS = 4  # candidate draws of 2n (at least 64) before settling for fewer valid grasps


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
