"""Franka Panda hand in the ACRONYM grasp frame: geometry, control points and key dimensions.

The ACRONYM grasp frame has its origin at the hand base (flange side), +z along the approach
direction and the fingers closing along x. The pybullet_data `panda_hand` link has its fingers
along y, so the link sits in the grasp frame at `T_GRASP_HAND = Rz(+90 deg)`:
`T_world_hand = T_world_grasp @ T_GRASP_HAND`.

Pure numpy/trimesh: importing this module never connects to pybullet (`pybullet_data` is a plain
data package).
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pybullet_data
import trimesh

__all__ = [
    "T_GRASP_HAND",
    "MAX_OPENING",
    "GRASP_CENTER",
    "GRASP_CENTER_Z",
    "FINGER_JOINT_Z",
    "FINGER_LENGTH",
    "FINGER_HALF_WIDTH",
    "CONTROL_POINTS",
    "CONTROL_POINT_SEGMENTS",
    "mesh_dir",
    "hand_link_meshes",
    "gripper_meshes",
    "gripper_mesh",
    "closing_region",
    "palm_pieces",
]

T_GRASP_HAND: np.ndarray = np.array(
    [[0.0, -1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
)
"""(4, 4) pose of the pybullet_data `panda_hand` link in the ACRONYM grasp frame (Rz(+90 deg))."""

MAX_OPENING: float = 0.08
"""Largest distance between the finger pads (m); each finger joint travels 0..0.04 m."""

GRASP_CENTER_Z: float = 0.10
GRASP_CENTER: np.ndarray = np.array([0.0, 0.0, GRASP_CENTER_Z])
"""(3,) grasp centre in the grasp frame: where ACRONYM's sampler puts the chord midpoint."""

FINGER_JOINT_Z: float = 0.0584
"""Height of both prismatic finger joints above the hand base (m), from panda.urdf."""

FINGER_LENGTH: float = 0.0538
"""Finger extent along +z from the joint (the fingertips reach z = 0.1122)."""

FINGER_HALF_WIDTH: float = 0.0105
"""Half of the finger width along the grasp-frame y axis (m)."""

CONTROL_POINTS: np.ndarray = np.array(
    [
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 0.066],
        [0.041, 0.0, 0.066],
        [-0.041, 0.0, 0.066],
        [0.041, 0.0, 0.11217],
        [-0.041, 0.0, 0.11217],
    ]
)
"""(6, 3) ACRONYM gripper marker points in the grasp frame (m)."""

CONTROL_POINT_SEGMENTS: np.ndarray = np.array([[0, 1], [2, 3], [2, 4], [3, 5]])
"""(4, 2) index pairs into CONTROL_POINTS: stem, cross-bar, two fingers (for drawing)."""


def mesh_dir() -> Path:
    """Folder of the pybullet_data Franka collision meshes (hand.obj, finger.obj)."""
    return Path(pybullet_data.getDataPath()) / "franka_panda" / "meshes" / "collision"


@functools.cache
def hand_link_meshes() -> dict[str, trimesh.Trimesh]:
    """Collision meshes in their own URDF link frames: {"palm", "finger"} (the left finger).

    The right finger is the left one rotated by pi about z, as in panda.urdf.
    """
    out = {}
    for key, name in (("palm", "hand.obj"), ("finger", "finger.obj")):
        mesh = trimesh.load(mesh_dir() / name, force="mesh", process=False)
        mesh.merge_vertices()
        out[key] = mesh
    return out


def gripper_meshes(opening: float = MAX_OPENING) -> dict[str, trimesh.Trimesh]:
    """The hand's collision meshes posed in the ACRONYM grasp frame.

    Args:
        opening: distance between the finger pads in metres, 0..MAX_OPENING.
    Returns:
        {"palm", "left_finger", "right_finger"}: fresh trimesh copies (safe to modify).
        The left finger is at +x of the grasp frame.
    """
    if not 0.0 <= opening <= MAX_OPENING + 1e-9:
        raise ValueError(f"opening must lie in [0, {MAX_OPENING}] m, got {opening}")
    q = opening / 2.0
    links = hand_link_meshes()
    finger_left = np.eye(4)
    finger_left[:3, 3] = [0.0, q, FINGER_JOINT_Z]  # hand frame: joint1 slides along +y
    finger_right = np.eye(4)
    finger_right[:3, :3] = trimesh.transformations.rotation_matrix(np.pi, [0, 0, 1])[:3, :3]
    finger_right[:3, 3] = [0.0, -q, FINGER_JOINT_Z]
    poses = {"palm": np.eye(4), "left_finger": finger_left, "right_finger": finger_right}
    out = {}
    for name, pose in poses.items():
        mesh = (links["palm"] if name == "palm" else links["finger"]).copy()
        mesh.apply_transform(T_GRASP_HAND @ pose)
        out[name] = mesh
    # Hand +y maps to grasp -x under Rz(+90); name the fingers by their grasp-frame side.
    out["left_finger"], out["right_finger"] = out["right_finger"], out["left_finger"]
    return out


def gripper_mesh(opening: float = MAX_OPENING) -> trimesh.Trimesh:
    """The whole hand as one mesh in the grasp frame (for drawing and collision checks)."""
    return trimesh.util.concatenate(list(gripper_meshes(opening).values()))


def closing_region(opening: float = MAX_OPENING) -> tuple[np.ndarray, np.ndarray]:
    """Box swept by the finger pads while closing, in the grasp frame.

    Returns:
        (extents (3,), centre (3,)): an axis-aligned box; anything a closing hand can hold
        intersects it.
    """
    z0, z1 = FINGER_JOINT_Z, FINGER_JOINT_Z + FINGER_LENGTH
    extents = np.array([opening, 2.0 * FINGER_HALF_WIDTH, z1 - z0])
    centre = np.array([0.0, 0.0, 0.5 * (z0 + z1)])
    return extents, centre


def _clip_convex(hull: trimesh.Trimesh, axis: int, lo: float, hi: float) -> trimesh.Trimesh | None:
    """The convex mesh `hull` clipped to lo <= x[axis] <= hi (exact for convex input)."""
    v = hull.vertices
    points = [v[(v[:, axis] >= lo) & (v[:, axis] <= hi)]]
    a, b = v[hull.edges_unique[:, 0]], v[hull.edges_unique[:, 1]]
    for plane in (lo, hi):
        da, db = a[:, axis] - plane, b[:, axis] - plane
        cross = (da * db) < 0
        t = (da[cross] / (da[cross] - db[cross]))[:, None]
        points.append(a[cross] + t * (b[cross] - a[cross]))
    points = np.concatenate(points)
    if len(points) < 4 or np.ptp(points, axis=0).min() < 1e-6:
        return None
    return trimesh.convex.convex_hull(points)


def palm_pieces(splits_y: int = 4, splits_z: int = 2) -> list[trimesh.Trimesh]:
    """The palm cut into convex slabs in the `panda_hand` link frame.

    The palm mesh is convex, so the slabs are an exact decomposition. Physics engines test each
    piece's bounding box against the object's triangles: small pieces overlap far fewer
    triangles than one 20 cm hull, which makes trials against meshes several times faster.
    """
    pieces = [hand_link_meshes()["palm"].convex_hull]
    for axis, splits in ((1, splits_y), (2, splits_z)):
        clipped = []
        for piece in pieces:
            cuts = np.linspace(*piece.bounds[:, axis], splits + 1)
            for lo, hi in zip(cuts[:-1], cuts[1:]):
                part = _clip_convex(piece, axis, lo, hi)
                if part is not None:
                    clipped.append(part)
        pieces = clipped
    return pieces
