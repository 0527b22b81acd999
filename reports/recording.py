"""rerun-sdk recordings: objects with grasps drawn as ACRONYM gripper markers."""

from __future__ import annotations

import uuid
from pathlib import Path

import numpy as np
import trimesh

from grasp_bench.bench.data.show import marker_strips

__all__ = ["open_recording", "log_cloud", "log_mesh", "log_grasp_markers", "log_grasps", "SUCCESS_RGB",
           "FAILURE_RGB", "UNSCORED_RGB", "CLOUD_RGB"]  # fmt: skip

SUCCESS_RGB = (40, 180, 70)
FAILURE_RGB = (220, 50, 40)
UNSCORED_RGB = (240, 170, 30)  # grasps nobody has simulated (e.g. `grasp-bench predict`)
CLOUD_RGB = (60, 90, 200)


def open_recording(path: Path, application_id: str = "grasp_bench"):
    """A non-global rerun recording streaming to `path` (an .rrd file)."""
    import rerun as rr

    rec = rr.RecordingStream(application_id, recording_id=str(uuid.uuid4()))
    rec.save(str(path))
    return rec


def log_cloud(rec, entity: str, cloud: np.ndarray) -> None:
    """Log an (N, 3) point cloud once, outside any timeline."""
    import rerun as rr

    rec.log(entity, rr.Points3D(np.asarray(cloud, np.float32), radii=0.0015, colors=CLOUD_RGB), static=True)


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
        log_cloud(rec, f"{entity}/cloud", cloud)


def log_grasp_markers(rec, entity: str, poses: np.ndarray, colors: np.ndarray | tuple[int, int, int]) -> None:
    """Log (n, 4, 4) grasps as ACRONYM marker line strips, one RGB per grasp or one for all;
    non-finite poses are left out."""
    import rerun as rr

    finite = np.isfinite(poses).all(axis=(1, 2))
    per_grasp = np.broadcast_to(np.asarray(colors, np.uint8), (len(poses), 3))[finite]
    strips = marker_strips(poses[finite]).reshape(-1, 4, 3)  # two polylines per grasp
    rec.log(entity, rr.LineStrips3D(strips.astype(np.float32), colors=np.repeat(per_grasp, 2, axis=0),
                                    radii=0.0008))  # fmt: skip


def log_grasps(rec, entity: str, poses: np.ndarray, success: np.ndarray) -> None:
    """Log grasps as marker line strips, green for success and red for failure."""
    success = np.asarray(success, bool)
    log_grasp_markers(rec, entity, poses, np.where(success[:, None], SUCCESS_RGB, FAILURE_RGB))
