"""The cloud filter's geometry, against constructions of its own: points placed in a finger,
between the fingers, behind the palm; rotated grasps and clouds; batches of any size."""

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.sim import cloud_filter
from grasp_bench.sim.cloud_filter import CloudFilter, collision_counts, parse_filter, path_collisions
from grasp_bench.sim.gripper import MAX_OPENING, gripper_meshes

_BETWEEN = np.array([[0.0, 0.0, 0.09], [0.01, 0.002, 0.085], [-0.01, -0.002, 0.095]])  # inside the pads' box


def _hand(**kw) -> CloudFilter:
    return CloudFilter(**{"margin": 0.0, "approach": 0.0, **kw})


def test_a_point_inside_a_finger_is_a_collision_and_points_between_the_fingers_pass():
    finger = gripper_meshes(MAX_OPENING)["left_finger"].convex_hull
    inside = finger.centroid
    assert finger.contains([inside])[0]  # trimesh's own test: the point is in the finger
    pose = np.eye(4)[None]
    assert _hand().keep(pose, _BETWEEN).tolist() == [True]
    rejected = _hand().rejections(pose, np.vstack([_BETWEEN, inside]))
    assert rejected["collision"].tolist() == [True] and rejected["empty"].tolist() == [False]


def test_nothing_between_the_fingers_is_empty_and_min_points_counts_them():
    far = np.array([[0.5, 0.5, 0.5]])
    pose = np.eye(4)[None]
    assert _hand().rejections(pose, far) == {"collision": [False], "empty": [True]}
    assert _hand(min_points=3).keep(pose, _BETWEEN).tolist() == [True]
    assert _hand(min_points=4).keep(pose, _BETWEEN).tolist() == [False]
    assert _hand(checks=("collision",)).keep(pose, far).tolist() == [True]  # the check alone


def test_the_margin_grows_the_hand_and_the_approach_path_reaches_behind_the_palm():
    finger = gripper_meshes(MAX_OPENING)["left_finger"].convex_hull
    outer = np.argmax(finger.area_faces * finger.face_normals[:, 0])  # the biggest face towards +x
    probe = finger.triangles_center[outer][None] + 0.001 * finger.face_normals[outer]  # 1 mm out of it
    assert trimesh.proximity.signed_distance(finger, probe)[0] == pytest.approx(-0.001, abs=1e-6)
    cloud, pose = np.vstack([_BETWEEN, probe]), np.eye(4)[None]
    assert _hand(margin=0.0005).keep(pose, cloud).tolist() == [True]
    assert _hand(margin=0.0015).keep(pose, cloud).tolist() == [False]
    palm = gripper_meshes(MAX_OPENING)["palm"].convex_hull
    # 1 mm behind the palm's lowest vertex (where its extruded profile is as deep as the palm)
    behind = (palm.vertices[np.argmin(palm.vertices[:, 2])] - [0.0, 0.0, 0.001])[None]
    assert not palm.contains(behind)[0] and palm.contains(behind + [0.0, 0.0, 0.0025])[0]  # backed off 2.5 mm
    cloud = np.vstack([_BETWEEN, behind])
    assert _hand(approach=0.0).keep(pose, cloud).tolist() == [True]
    assert _hand(approach=0.0025).keep(pose, cloud).tolist() == [False]


def test_a_rotated_grasp_gives_the_verdict_of_the_cloud_rotated_inversely():
    rng = np.random.default_rng(0)
    cloud = np.asarray(trimesh.sample.sample_surface(trimesh.creation.box((0.05, 0.03, 0.1)), 800, seed=1)[0])
    poses = np.tile(np.eye(4), (300, 1, 1))
    poses[:, :3, :3] = Rotation.random(300, random_state=2).as_matrix()
    poses[:, :3, 3] = rng.uniform(-0.12, 0.12, (300, 3))
    R = Rotation.random(random_state=3).as_matrix()
    turned = poses.copy()
    turned[:, :3, :3] = R @ poses[:, :3, :3]
    turned[:, :3, 3] = poses[:, :3, 3] @ R.T
    check = CloudFilter()
    moved_grasps = check.rejections(turned, cloud)
    moved_cloud = check.rejections(poses, cloud @ R)  # R^T p for every point
    for name in ("collision", "empty"):
        np.testing.assert_array_equal(moved_grasps[name], moved_cloud[name])
    kept = check.keep(poses, cloud)
    assert 0 < kept.sum() < len(kept)  # both verdicts occur: the test can fail


def test_batches_of_any_size_give_each_grasp_its_own_verdict(monkeypatch):
    rng = np.random.default_rng(4)
    cloud = rng.uniform(-0.05, 0.05, (300, 3))
    poses = np.tile(np.eye(4), (50, 1, 1))
    poses[:, :3, :3] = Rotation.random(50, random_state=5).as_matrix()
    poses[:, :3, 3] = rng.uniform(-0.1, 0.1, (50, 3))
    poses[7, 0, 0] = np.nan  # no hand can be placed there
    check = CloudFilter()
    whole = check.keep(poses, cloud)
    one_by_one = np.concatenate([check.keep(p[None], cloud) for p in poses])
    monkeypatch.setattr(cloud_filter, "_CHUNK_POINTS", 7 * len(cloud))  # batches of 7 grasps
    np.testing.assert_array_equal(check.keep(poses, cloud), whole)
    np.testing.assert_array_equal(whole, one_by_one)
    assert not whole[7] and whole.shape == (50,)
    assert check.keep(np.zeros((0, 4, 4)), cloud).shape == (0,)


def test_the_approach_path_holds_every_slide_along_it():
    rng = np.random.default_rng(6)
    local = rng.uniform([-0.06, -0.04, -0.02], [0.06, 0.04, 0.12], (20, 400, 3))
    shifts = np.linspace(0.0, 0.01, 41)
    sampled = collision_counts(local, shifts, 0.001)
    path = path_collisions(local, 0.01, 0.001)
    assert (path >= sampled.max(axis=1)).all() and (path > 0).any()
    np.testing.assert_array_equal(path_collisions(local, 0.0, 0.001), collision_counts(local, np.zeros(1), 0.001)[:, 0])


def test_filter_names_and_settings_are_checked():
    assert parse_filter("cloud") == ("collision", "empty") and parse_filter("none") == ()
    with pytest.raises(GraspBenchError, match="unknown filter 'colision'. Did you mean 'collision'"):
        parse_filter("colision")
    with pytest.raises(GraspBenchError, match="margin"):
        CloudFilter(margin=-0.001)
    with pytest.raises(GraspBenchError, match="min_points"):
        CloudFilter(min_points=0)
    assert CloudFilter(checks=("empty", "collision")).key() == CloudFilter().key()  # one order
