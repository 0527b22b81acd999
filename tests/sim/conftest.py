"""Shared fixtures of the simulator tests (data copied under tests/data/acronym)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

from grasp_bench.sim import SimObject
from grasp_bench.sim.acronym_h5 import AcronymGrasps, read_acronym_h5
from grasp_bench.sim.procedural import grasp_pose

DATA = Path(__file__).resolve().parents[1] / "data" / "acronym"
MUG_H5 = DATA / "grasps" / "Mug_10f6e09036350e92b3f21f1137c3c347_0.0002682457830986903.h5"
GRIPPER_STL = DATA / "franka_gripper_collision_mesh.stl"


@pytest.fixture(scope="session")
def mug() -> AcronymGrasps:
    return read_acronym_h5(MUG_H5, DATA)


def box(size: float | tuple[float, float, float], mass: float = 0.05) -> SimObject:
    extents = (size,) * 3 if np.isscalar(size) else size
    return SimObject.from_mesh(trimesh.creation.box(extents), mass=mass, name=f"box{extents}")


def centred_grasp(offset: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    """Side grasp closing along world x, approaching along world y, centred at `offset`."""
    return grasp_pose(np.asarray(offset), np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
