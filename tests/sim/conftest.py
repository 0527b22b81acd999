"""Shared fixtures of the simulator tests (data copied under tests/fixtures/acronym), and the
optional folder of FleX-labelled ACRONYM objects that the slow agreement tests read."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import trimesh

from grasp_bench.bench.calibration.flex.acronym_h5 import AcronymGrasps, read_acronym_h5
from grasp_bench.sim import SimObject
from grasp_bench.sim.procedural import grasp_pose

DATA = Path(__file__).resolve().parents[1] / "fixtures" / "acronym"
MUG_H5 = DATA / "grasps" / "Mug_10f6e09036350e92b3f21f1137c3c347_0.0002682457830986903.h5"
GRIPPER_STL = DATA / "franka_gripper_collision_mesh.stl"

# A folder in ACRONYM's layout (grasps/*.h5, meshes/...) with the 19 FleX-labelled objects beside
# the Mug that the simulator was calibrated on (docs/simulator.md); not in the repository. The
# tests that need it skip, saying so, where the variable is unset or names no such folder.
ACRONYM_DIR_ENV = "GRASP_BENCH_ACRONYM_DIR"


def acronym_dir_skip(needs: str = "") -> pytest.MarkDecorator:
    """Skip unless `$GRASP_BENCH_ACRONYM_DIR` is a folder (holding `needs`, relative to it)."""
    folder = acronym_dir()
    present = folder is not None and (folder / needs).exists()
    return pytest.mark.skipif(not present, reason=f"needs ${ACRONYM_DIR_ENV}: a folder of FleX-labelled "
                                                  f"ACRONYM objects{' with ' + needs if needs else ''}")


def acronym_dir() -> Path | None:
    """The folder `$GRASP_BENCH_ACRONYM_DIR` names, or None when it is unset or not a folder."""
    value = os.environ.get(ACRONYM_DIR_ENV)
    return Path(value) if value and Path(value).is_dir() else None


@pytest.fixture(scope="session")
def mug() -> AcronymGrasps:
    return read_acronym_h5(MUG_H5, DATA)


def box(size: float | tuple[float, float, float], mass: float = 0.05) -> SimObject:
    extents = (size,) * 3 if np.isscalar(size) else size
    return SimObject.from_mesh(trimesh.creation.box(extents), mass=mass, name=f"box{extents}")


def centred_grasp(offset: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    """Side grasp closing along world x, approaching along world y, centred at `offset`."""
    return grasp_pose(np.asarray(offset), np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
