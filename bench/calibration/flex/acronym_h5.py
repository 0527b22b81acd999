"""An ACRONYM grasp file as the simulator needs it: the scaled object, its grasps, FleX labels.

The file itself is read by the project's one ACRONYM reader (`bench.data.acronym`); this module
only turns its record into a `SimObject` with the file's mass and friction.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from grasp_bench.bench.data.acronym import read_grasp_file
from grasp_bench.sim.objects import SimObject


@dataclass(frozen=True)
class AcronymGrasps:
    """Attributes:
    obj: the scaled object with the file's mass and friction.
    grasps: (n, 4, 4) hand poses in the scaled mesh frame.
    labels: (n,) bool FleX `object_in_gripper` labels, or None when the file has none (e.g. a
        file labelled by this project's simulator).
    """

    obj: SimObject
    grasps: np.ndarray
    labels: np.ndarray | None


def read_acronym_h5(path: str | Path, mesh_root: str | Path) -> AcronymGrasps:
    """Read grasps, FleX labels, mesh (scaled by `object/scale`), mass and friction.

    Args:
        path: the .h5 grasp file.
        mesh_root: folder that `object/file` is relative to.
    Raises:
        GraspBenchError: missing file or key (`DataFileError`); InvalidMeshError for a bad mesh.
    """
    record = read_grasp_file(path, mesh_root, load_extras=False)
    obj = SimObject.from_mesh(record.mesh_file, scale=record.scale, mass=record.mass,
                              friction=record.friction, name=record.mesh_file.name)
    labels = record.success if record.label_source == "flex" else None
    return AcronymGrasps(obj, record.transforms, labels)
