"""Gripper description: ACRONYM frame against the ACRONYM collision STL, key dimensions."""

import numpy as np
import trimesh

from grasp_bench.sim import gripper

from .conftest import GRIPPER_STL


def test_acronym_frame_matches_collision_stl_within_1mm():
    stl = trimesh.load(GRIPPER_STL, force="mesh")
    ours = gripper.gripper_mesh(gripper.MAX_OPENING)
    np.testing.assert_allclose(ours.bounds, stl.bounds, atol=1e-3)


def test_hand_frame_is_rz_plus_90():
    np.testing.assert_allclose(gripper.T_GRASP_HAND[:3, :3] @ [0, 1, 0], [-1, 0, 0], atol=1e-12)
    assert np.isclose(np.linalg.det(gripper.T_GRASP_HAND[:3, :3]), 1.0)


def test_fingers_sit_at_plus_minus_x_and_move_with_opening():
    meshes = gripper.gripper_meshes(0.02)
    assert meshes["left_finger"].bounds[0, 0] > 0.0 > meshes["right_finger"].bounds[1, 0]
    np.testing.assert_allclose(meshes["left_finger"].bounds[0, 0], 0.01, atol=2e-4)


def test_control_points_and_dimensions():
    assert gripper.CONTROL_POINTS.shape == (6, 3)
    assert np.allclose(gripper.CONTROL_POINTS[4], [0.041, 0.0, 0.11217])
    assert gripper.CONTROL_POINT_SEGMENTS.max() < len(gripper.CONTROL_POINTS)
    assert gripper.MAX_OPENING == 0.08 and np.allclose(gripper.GRASP_CENTER, [0, 0, 0.10])
    extents, centre = gripper.closing_region()
    assert centre[2] - extents[2] / 2 >= gripper.FINGER_JOINT_Z - 1e-9


def test_palm_pieces_are_an_exact_convex_split():
    palm = gripper.hand_link_meshes()["palm"]
    pieces = gripper.palm_pieces()
    assert len(pieces) > 1 and all(p.is_convex for p in pieces)
    assert np.isclose(sum(p.volume for p in pieces), palm.convex_hull.volume, rtol=1e-6)
