"""Checks of what `evaluate_grasps` is given, done before any worker starts.

Kept apart from the evaluation loop so every entry point (the `evaluate` command, the sweep,
the dataset build) refuses the same inputs with the same one-line message.
"""

from __future__ import annotations

import numpy as np

from grasp_bench.sim.config import SimConfig
from grasp_bench.sim.errors import InvalidGraspsError, InvalidMeshError
from grasp_bench.sim.objects import SimObject

__all__ = ["PYBULLET_MAX_INDICES", "PYBULLET_MAX_VERTICES", "as_grasp_array", "check_mesh_limits"]

# pybullet's fixed buffers for a mesh given by vertices and indices (B3_MAX_NUM_VERTICES and
# B3_MAX_NUM_INDICES); beyond them createCollisionShape fails with no reason given.
PYBULLET_MAX_VERTICES = 131_072
PYBULLET_MAX_INDICES = 524_288


def as_grasp_array(grasps: object) -> np.ndarray:
    """`grasps` as an (n, 4, 4) float64 array, refusing types that would change its values.

    float32 and float64 pass, and integer arrays (converted exactly). float16 is refused: its
    rounding (about 1e-3) exceeds the simulator's 1e-4 rotation check, so most poses would
    silently become `invalid_pose`. Complex, boolean, string and object arrays are refused
    rather than cast (a cast drops the imaginary part or parses text as numbers).

    Raises:
        InvalidGraspsError: another dtype, or not of shape (n, 4, 4).
    """
    try:
        arr = np.asarray(grasps)
    except (TypeError, ValueError) as exc:  # ragged nested lists
        raise InvalidGraspsError(f"grasps must be a numeric (n, 4, 4) array ({exc})") from exc
    kind, dtype = arr.dtype.kind, arr.dtype
    if kind == "f" and dtype.newbyteorder("=") not in (np.float32, np.float64):  # either byte order
        raise InvalidGraspsError(
            f"grasps of dtype {dtype} are too coarse for the rotation check; give float32 or "
            "float64 (e.g. grasps.astype(np.float64))"
        )
    if kind not in "fiu":
        raise InvalidGraspsError(f"grasps must be float32, float64 or integer numbers, got dtype {dtype}")
    if arr.ndim != 3 or arr.shape[1:] != (4, 4):
        raise InvalidGraspsError(f"grasps must have shape (n, 4, 4), got {arr.shape}")
    return arr.astype(np.float64, copy=False)


_REMEDY = "simplify the mesh, or simulate its V-HACD decomposition (--object-collision vhacd)"


def check_mesh_limits(obj: SimObject, config: SimConfig, remedy: str = _REMEDY) -> None:
    """Refuse an object whose exact mesh exceeds what pybullet accepts as a collision shape.

    `remedy` ends the message: what the caller's user can do (the default names the `evaluate`
    option; a caller without it says what it offers instead).

    Raises:
        InvalidMeshError: too many vertices or triangle indices for `object_collision="mesh"`
            (a V-HACD decomposition is made of small convex pieces and has no such limit).
    """
    if config.object_collision != "mesh":
        return
    n_vertices, n_indices = len(obj.vertices), 3 * len(obj.faces)
    if n_vertices > PYBULLET_MAX_VERTICES or n_indices > PYBULLET_MAX_INDICES:
        raise InvalidMeshError(
            f"{obj.name}: {n_vertices} vertices and {n_indices // 3} faces exceed pybullet's limit "
            f"for a mesh collision shape ({PYBULLET_MAX_VERTICES} vertices, "
            f"{PYBULLET_MAX_INDICES // 3} faces); {remedy}"
        )
