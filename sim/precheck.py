"""Geometric pre-checks with python-fcl against the exact object mesh (no physics).

* `invalid_pose`: non-finite entries, a non-rotation, a bad last row.
* `collision_at_start`: the open hand intersects the mesh at the grasp or pre-grasp pose.
* `nothing_between_fingers`: the mesh misses the box swept by the closing finger pads.
"""

from __future__ import annotations

import fcl
import numpy as np
import trimesh

from grasp_bench.sim import gripper
from grasp_bench.sim.verdict import Reason

_ROTATION_TOL = 1e-4
# Palm centre and the two finger centres in the grasp frame (m).
_BODY_POINTS = np.array([[0.0, 0.0, 0.03], [0.05, 0.0, 0.09], [-0.05, 0.0, 0.09]])


def valid_poses(grasps: np.ndarray) -> np.ndarray:
    """(n,) bool: finite, last row [0, 0, 0, 1], R orthonormal with det +1 (to 1e-4)."""
    finite = np.isfinite(grasps).all(axis=(1, 2))
    safe = np.where(finite[:, None, None], grasps, 0.0)
    rot = safe[:, :3, :3]
    ortho = np.abs(rot @ rot.transpose(0, 2, 1) - np.eye(3)).max(axis=(1, 2)) < _ROTATION_TOL
    det = np.abs(np.linalg.det(rot) - 1.0) < _ROTATION_TOL
    last = np.abs(safe[:, 3] - [0.0, 0.0, 0.0, 1.0]).max(axis=1) < 1e-9
    return finite & ortho & det & last


def _bvh(vertices: np.ndarray, faces: np.ndarray) -> fcl.BVHModel:
    model = fcl.BVHModel()
    model.beginModel(len(vertices), len(faces))
    model.addSubModel(np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int32))
    model.endModel()
    return model


class PreChecker:
    """Collision queries of the open hand against one object mesh.

    Args:
        vertices: (V, 3) object mesh vertices in its frame (m).
        faces: (F, 3) triangle indices.
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray) -> None:
        self._object = fcl.CollisionObject(_bvh(vertices, faces), fcl.Transform())
        self._hand = [
            fcl.CollisionObject(_bvh(m.vertices, m.faces), fcl.Transform())
            for m in gripper.gripper_meshes(gripper.MAX_OPENING).values()
        ]
        # Surface-against-surface tests miss a hand buried inside a solid: for closed meshes also
        # test whether points of the palm and both fingers lie inside.
        mesh = trimesh.Trimesh(vertices, faces, process=False)
        self._solid = mesh if mesh.is_watertight else None
        extents, self._region_centre = gripper.closing_region(gripper.MAX_OPENING)
        self._region = fcl.CollisionObject(fcl.Box(*extents), fcl.Transform())

    def _collides(self, geom: fcl.CollisionObject, pose: np.ndarray) -> bool:
        geom.setTransform(fcl.Transform(pose[:3, :3], pose[:3, 3]))
        return fcl.collide(geom, self._object, fcl.CollisionRequest(), fcl.CollisionResult()) > 0

    def hand_collides(self, pose: np.ndarray) -> bool:
        """Whether the open hand at grasp-frame `pose` (4, 4) intersects the mesh."""
        return any(self._collides(piece, pose) for piece in self._hand)

    def something_between_fingers(self, pose: np.ndarray) -> bool:
        """Whether the mesh intersects the closing region of the hand at `pose` (4, 4)."""
        box_pose = pose.copy()
        box_pose[:3, 3] = pose[:3, :3] @ self._region_centre + pose[:3, 3]
        return self._collides(self._region, box_pose)

    def buried(self, poses: np.ndarray) -> np.ndarray:
        """(n,) bool: some hand point lies inside the (closed) mesh, for poses (n, 4, 4)."""
        if self._solid is None or len(poses) == 0:
            return np.zeros(len(poses), dtype=bool)
        points = np.einsum("nij,kj->nki", poses[:, :3, :3], _BODY_POINTS) + poses[:, None, :3, 3]
        return self._solid.contains(points.reshape(-1, 3)).reshape(len(poses), -1).any(axis=1)

    def check(self, grasps: np.ndarray, pregrasp_offset: float = 0.0) -> list[Reason | None]:
        """Pre-check a batch.

        Args:
            grasps: (n, 4, 4) grasp poses in the object frame.
            pregrasp_offset: the hand is also checked this far back along its -z axis (m).
        Returns:
            n entries: a failure Reason, or None when the grasp must be simulated.
        """
        valid = valid_poses(grasps)
        buried = np.zeros(len(grasps), dtype=bool)
        buried[valid] = self.buried(grasps[valid])
        out: list[Reason | None] = []
        back = np.eye(4)
        back[2, 3] = -pregrasp_offset
        for pose, ok, inside in zip(grasps, valid, buried):
            if not ok:
                out.append(Reason.INVALID_POSE)
            elif inside or self.hand_collides(pose) or (
                pregrasp_offset > 0 and self.hand_collides(pose @ back)
            ):
                out.append(Reason.COLLISION_AT_START)
            elif not self.something_between_fingers(pose):
                out.append(Reason.NOTHING_BETWEEN_FINGERS)
            else:
                out.append(None)
        return out
