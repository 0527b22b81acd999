"""Objects in any orientation: the seeded rotation a sweep presents each (object, seed) in.

A robot does not see objects in their canonical pose, so under `--orientation random` the sweep
shows every method the same object, for the same seed, in one rotation R drawn uniformly on
SO(3): the observation cloud (and the oracle's reference grasps) are rotated about the origin of
the object frame, x -> R x, and the (n, 4, 4) grasps a method returns are mapped back to the
object frame, G_obj = [R^T 0; 0 1] G, before they are simulated and scored. The mapping is exact
because the simulated trial only sees the grasp in the object frame (the world is fixed to the
hand, `sim/engine.py` places the object at inv(G)) and the simulator has no gravity
(`SimConfig.gravity` defaults to 0, as in ACRONYM/FleX).

R depends on the object id and the seed alone: not on the method, the budget T, the order of
the jobs or the Python process (a sha256 digest seeds numpy's generator, never `hash()`).
Light on purpose (numpy and scipy only), so training code can import it for its validation
curve without the simulator or torch.
"""

from __future__ import annotations

import dataclasses
import hashlib

import numpy as np
from scipy.spatial.transform import Rotation

from grasp_bench.bench.core.interface import ObjectObservation

__all__ = ["ORIENTATIONS", "object_rotation", "rotate_observation", "grasps_to_object_frame",
           "presentation_rotation"]

ORIENTATIONS = ("random", "canonical")  # `grasp-bench sweep --orientation`, default first
_DOMAIN = b"grasp-bench/orientation/v1"  # changing it changes every rotation: bump with care


def object_rotation(object_id: str, seed: int) -> np.ndarray:
    """The (3, 3) float64 rotation, uniform on SO(3), that (object_id, seed) is presented in."""
    digest = hashlib.sha256(_DOMAIN + b"\0" + object_id.encode() + b"\0" + str(int(seed)).encode())
    entropy = int.from_bytes(digest.digest(), "big")
    rng = np.random.default_rng(np.random.SeedSequence(entropy))
    return Rotation.random(random_state=rng).as_matrix().astype(np.float64)


def presentation_rotation(orientation: str, object_id: str, seed: int) -> np.ndarray:
    """R for a sweep's `--orientation`: `object_rotation` for `random`, the identity for `canonical`."""
    if orientation == "canonical":
        return np.eye(3)
    if orientation == "random":
        return object_rotation(object_id, seed)
    raise ValueError(f"unknown orientation {orientation!r} (choose {' or '.join(ORIENTATIONS)})")


def _homogeneous(R: np.ndarray) -> np.ndarray:
    R = np.asarray(R, dtype=np.float64)
    if R.shape != (3, 3):
        raise ValueError(f"rotation must be (3, 3), got {R.shape}")
    H = np.eye(4)
    H[:3, :3] = R
    return H


def rotate_observation(observation: ObjectObservation, R: np.ndarray) -> ObjectObservation:
    """The observation as seen with the object rotated by R about its frame's origin.

    The (N, 3) cloud becomes cloud @ R^T (computed in float64, stored float32 as before), and
    the (M, 4, 4) reference grasps, when present, R-rotated poses [R 0; 0 1] G, so that the
    oracle keeps returning positives of the object it is shown.
    """
    H = _homogeneous(R)
    cloud = np.asarray(observation.cloud, dtype=np.float64) @ H[:3, :3].T
    ref = observation.reference_grasps
    return dataclasses.replace(observation, cloud=cloud.astype(np.float32),
                               reference_grasps=None if ref is None else H @ ref)


def grasps_to_object_frame(poses: np.ndarray, R: np.ndarray) -> np.ndarray:
    """(n, 4, 4) grasps chosen in the rotated frame, expressed in the object frame: [R^T 0; 0 1] G.

    Float64 throughout; non-finite or non-rotation poses stay so (the simulator rejects them).
    """
    return _homogeneous(np.asarray(R, dtype=np.float64).T) @ np.asarray(poses, dtype=np.float64)
