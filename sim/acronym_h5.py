"""Minimal reader of one ACRONYM grasp file (h5), enough for simulation and calibration.

Kept to one function so that a fuller dataset loader can replace it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from grasp_bench.bench.errors import GraspBenchError
from grasp_bench.sim.objects import SimObject


@dataclass(frozen=True)
class AcronymGrasps:
    """Attributes:
    obj: the scaled object with the file's mass and friction.
    grasps: (n, 4, 4) hand poses in the scaled mesh frame.
    labels: (n,) bool FleX `object_in_gripper` labels, or None when absent.
    """

    obj: SimObject
    grasps: np.ndarray
    labels: np.ndarray | None


def read_acronym_h5(path: str | Path, mesh_root: str | Path) -> AcronymGrasps:
    """Read grasps, labels, mesh (scaled by `object/scale`), mass and friction.

    Args:
        path: the .h5 grasp file.
        mesh_root: folder that `object/file` is relative to.
    Raises:
        GraspBenchError: missing file or key; InvalidMeshError for a bad mesh.
    """
    import h5py

    path = Path(path)
    if not path.is_file():
        raise GraspBenchError(f"{path}: grasp file not found")
    try:
        with h5py.File(path, "r") as f:
            mesh_file = f["object/file"][()]
            mesh_file = mesh_file.decode() if isinstance(mesh_file, bytes) else str(mesh_file)
            scale = float(f["object/scale"][()])
            mass = float(f["object/mass"][()]) if "object/mass" in f else None
            friction = float(f["object/friction"][()]) if "object/friction" in f else None
            grasps = np.asarray(f["grasps/transforms"][()], dtype=np.float64)
            key = "grasps/qualities/flex/object_in_gripper"
            labels = np.asarray(f[key][()], dtype=bool) if key in f else None
    except KeyError as exc:
        raise GraspBenchError(f"{path}: not an ACRONYM grasp file (missing {exc})") from exc
    except OSError as exc:
        raise GraspBenchError(f"{path}: cannot read h5 ({exc})") from exc
    obj = SimObject.from_mesh(Path(mesh_root) / mesh_file, scale=scale, mass=mass,
                              friction=friction, name=Path(mesh_file).name)
    return AcronymGrasps(obj, grasps, labels)
