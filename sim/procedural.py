"""Procedural objects with grasps whose outcome is known by construction (tests, benchmarks)."""

from __future__ import annotations

import numpy as np
import trimesh

from grasp_bench.sim import gripper


def grasp_pose(center: np.ndarray, closing: np.ndarray, approach: np.ndarray) -> np.ndarray:
    """(4, 4) ACRONYM hand pose whose grasp centre is `center` (3,), fingers along `closing`
    (3,) and +z along `approach` (3,; made orthogonal to `closing`)."""
    x = np.asarray(closing, dtype=float)
    x = x / np.linalg.norm(x)
    z = np.asarray(approach, dtype=float)
    z = z - x * (z @ x)
    z = z / np.linalg.norm(z)
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    pose[:3, 3] = np.asarray(center, dtype=float) - gripper.GRASP_CENTER_Z * z
    return pose


def cylinder_with_grasps(n: int, radius: float = 0.025, height: float = 0.10,
                         seed: int = 0) -> tuple[trimesh.Trimesh, np.ndarray]:
    """An upright cylinder (centred at the origin) and n side grasps across its axis.

    Every grasp closes through the axis at a random height and angle with a horizontal
    approach: all are expected to hold (diameter 5 cm < 8 cm opening).
    Returns: (mesh, (n, 4, 4) grasps).
    """
    rng = np.random.default_rng(seed)
    mesh = trimesh.creation.cylinder(radius=radius, height=height, sections=48)
    phi = rng.uniform(0.0, 2.0 * np.pi, n)
    z = rng.uniform(-0.3 * height, 0.3 * height, n)
    grasps = np.stack([
        grasp_pose(np.array([0.0, 0.0, h]), np.array([np.cos(a), np.sin(a), 0.0]),
                   np.array([-np.sin(a), np.cos(a), 0.0]))
        for a, h in zip(phi, z)
    ])
    return mesh, grasps
