"""`oracle`: draws from the object's ground-truth successful grasps (the upper bound of a table)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from grasp_bench.methods.api import GraspBenchError, GraspSampler, ObjectObservation


class OracleSampler(GraspSampler):
    """Resamples, with replacement, the reference grasps the observation carries.

    Its success rate is the simulator's re-test rate of ground truth, and its EMD the
    ground-truth-vs-ground-truth floor: every learned method is read against these.
    """

    name = "oracle"
    description = "reference: ground-truth successful grasps, resampled (upper bound)"
    native_T = 1
    nfe_per_step = 0
    needs_checkpoint = False
    is_reference = True  # a bound the methods are read against
    ignores_budget = True  # no network: the same grasps at every T

    @classmethod
    def load(cls, checkpoint: Path | None = None, device: str = "cpu") -> OracleSampler:
        return cls()

    def encode(self, observation: ObjectObservation) -> np.ndarray:
        ref = observation.reference_grasps
        if ref is None or len(ref) == 0:
            raise GraspBenchError(
                f"oracle needs the reference grasps of {observation.object_id!r}, and it has none"
            )
        return ref

    def _sample(self, encoding: np.ndarray, n: int, T: int, seed: int) -> np.ndarray:
        index = np.random.default_rng(seed).integers(0, len(encoding), size=n)
        return encoding[index].copy()
