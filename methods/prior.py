"""`prior`: draws from the source distribution rho0 (the lower bound of a table)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from grasp_bench.methods.api import GraspSampler, ObjectObservation

# N(0, I) translations in the x8-scaled frame that SE3Dif, EquiGraspFlow and GraspMF train in,
# expressed in metres.
TRANSLATION_STD_M = 1.0 / 8.0


class PriorSampler(GraspSampler):
    """Haar-uniform rotation x Gaussian translation (std 0.125 m) around the cloud centroid.

    What every flow or diffusion sampler starts from: a method that does no better than this
    has learned nothing about the object.
    """

    name = "prior"
    description = "reference: Haar rotation x N(centroid, 0.125 m) translation (lower bound)"
    native_T = 1
    nfe_per_step = 0
    needs_checkpoint = False
    is_reference = True  # a bound the methods are read against
    ignores_budget = True  # no network: the same grasps at every T

    @classmethod
    def load(cls, checkpoint: Path | None = None, device: str = "cpu") -> PriorSampler:
        return cls()

    def encode(self, observation: ObjectObservation) -> np.ndarray:
        return observation.cloud.mean(axis=0, dtype=np.float64)

    def _sample(self, encoding: np.ndarray, n: int, T: int, seed: int) -> np.ndarray:
        rng = np.random.default_rng(seed)
        poses = np.tile(np.eye(4), (n, 1, 1))
        poses[:, :3, :3] = Rotation.random(n, random_state=rng).as_matrix()
        poses[:, :3, 3] = encoding + TRANSLATION_STD_M * rng.standard_normal((n, 3))
        return poses
