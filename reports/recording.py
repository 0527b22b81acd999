"""rerun-sdk recordings: objects with grasps drawn as ACRONYM gripper markers."""

from __future__ import annotations

import uuid
from pathlib import Path

import numpy as np
import trimesh

from grasp_bench.bench.data.show import marker_strips

__all__ = ["open_recording", "log_mesh", "log_grasps", "SUCCESS_RGB", "FAILURE_RGB"]

SUCCESS_RGB = (40, 180, 70)
FAILURE_RGB = (220, 50, 40)


def open_recording(path: Path, application_id: str = "grasp_bench"):
    """A non-global rerun recording streaming to `path` (an .rrd file)."""
    import rerun as rr

    rec = rr.RecordingStream(application_id, recording_id=str(uuid.uuid4()))
    rec.save(str(path))
    return rec


def log_mesh(rec, entity: str, mesh: trimesh.Trimesh, cloud: np.ndarray | None = None) -> None:
    """Log a mesh (and optionally its point cloud) once, outside any timeline."""
    import rerun as rr

    rec.log(
        f"{entity}/mesh",
        rr.Mesh3D(vertex_positions=np.asarray(mesh.vertices, np.float32),
                  triangle_indices=np.asarray(mesh.faces, np.uint32),
                  vertex_normals=np.asarray(mesh.vertex_normals, np.float32),
                  albedo_factor=(180, 180, 200, 255)),
        static=True,
    )
    if cloud is not None:
        rec.log(f"{entity}/cloud", rr.Points3D(np.asarray(cloud, np.float32), radii=0.0015,
                                               colors=(60, 90, 200)), static=True)


def log_grasps(rec, entity: str, poses: np.ndarray, success: np.ndarray) -> None:
    """Log grasps as marker line strips, green for success and red for failure."""
    import rerun as rr

    finite = np.isfinite(poses).all(axis=(1, 2))
    poses, success = poses[finite], np.asarray(success, bool)[finite]
    strips = marker_strips(poses).reshape(-1, 4, 3)  # two polylines per grasp
    colors = np.repeat(np.where(success[:, None], SUCCESS_RGB, FAILURE_RGB), 2, axis=0).astype(np.uint8)
    rec.log(entity, rr.LineStrips3D(strips.astype(np.float32), colors=colors, radii=0.0008))
