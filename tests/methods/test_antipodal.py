"""`antipodal`: normals, where its grasps close, the open-hand check, determinism, the fallback."""

import numpy as np
import pytest

from grasp_bench.bench.core.interface import ObjectObservation
from scipy.spatial import Delaunay

from grasp_bench.methods.antipodal.geometry import FRICTION_DEG, estimate_normals
from grasp_bench.methods.antipodal.hand import DEPTHS_M
from grasp_bench.methods.antipodal.sampler import AntipodalSampler
from grasp_bench.sim.gripper import MAX_OPENING, gripper_meshes


def _sphere(radius: float, n: int = 1024) -> np.ndarray:
    """Fibonacci points on a sphere about the origin."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = np.pi * (1.0 + 5**0.5) * i
    r = np.sqrt(1.0 - z**2)
    return radius * np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def _box(half: np.ndarray, n: int = 1024, seed: int = 0) -> np.ndarray:
    """Area-uniform points on the surface of an axis-aligned box about the origin."""
    rng = np.random.default_rng(seed)
    areas = np.array([half[1] * half[2], half[0] * half[2], half[0] * half[1]])
    face = rng.choice(3, size=n, p=areas / areas.sum())
    points = rng.uniform(-half, half, size=(n, 3))
    points[np.arange(n), face] = rng.choice([-1.0, 1.0], size=n) * half[face]
    return points


def _cylinder(radius: float, height: float, n: int = 1024, seed: int = 0) -> np.ndarray:
    """Points on the side of a z-axis cylinder about the origin (the caps left open)."""
    rng = np.random.default_rng(seed)
    angle = rng.uniform(0.0, 2.0 * np.pi, n)
    return np.stack([radius * np.cos(angle), radius * np.sin(angle), rng.uniform(-height / 2, height / 2, n)], 1)


def _grasps(cloud: np.ndarray, n: int = 64, seed: int = 0, offset=(0.3, -0.2, 0.1)) -> np.ndarray:
    """n grasps of `cloud` shifted by `offset`, mapped back to the cloud's own frame."""
    sampler = AntipodalSampler.load()
    obs = ObjectObservation("shape", (cloud + offset).astype(np.float32))
    result = sampler.sample(sampler.encode(obs), n=n, seed=seed)
    assert result.nfe == 0
    poses = result.poses.copy()
    poses[:, :3, 3] -= offset
    return poses


def _closing_points(poses: np.ndarray) -> np.ndarray:
    """(n, D, 3) the points on each hand's approach axis at the depths the sampler places the
    pair midpoint at."""
    return poses[:, None, :3, 3] + DEPTHS_M[None, :, None] * poses[:, None, :3, 2]


def _points_in_open_hand(cloud: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """(n,) cloud points inside the convex hull of the palm or a finger of each open hand
    (a Delaunay point location, independent of the sampler's halfspace test)."""
    local = (cloud[None] - poses[:, None, :3, 3]) @ poses[:, :3, :3]
    parts = [Delaunay(mesh.vertices) for mesh in gripper_meshes(MAX_OPENING).values()]
    inside = np.zeros(local.shape[:2], dtype=bool)
    for part in parts:
        inside |= part.find_simplex(local.reshape(-1, 3)).reshape(local.shape[:2]) >= 0
    return inside.sum(axis=1)


def test_sphere_normals_point_outward():
    cloud = _sphere(0.05) + [0.1, 0.2, -0.3]
    normals = estimate_normals(cloud)
    analytic = (cloud - [0.1, 0.2, -0.3]) / 0.05
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-9)
    assert np.einsum("ni,ni->n", normals, analytic).min() > 0.99


def test_box_grasps_close_across_its_narrow_side_through_the_middle_collision_free():
    half = np.array([0.02, 0.06, 0.075])  # only the 4 cm side fits the 8 cm opening
    cloud = _box(half)
    poses = _grasps(cloud)
    closing = poses[:, :3, 0]
    assert np.abs(closing[:, 0]).min() > np.cos(np.radians(FRICTION_DEG + 5)), "closing axis off the 4 cm side"
    on_axis = _closing_points(poses)
    inside = (np.abs(on_axis) <= half + 1e-9).all(axis=-1) & (np.abs(on_axis[..., 0]) < 0.005)
    assert inside.any(axis=1).all(), "some grasp's closing line misses the box's middle"
    assert (_points_in_open_hand(cloud, poses) == 0).all()
    assert len({p.tobytes() for p in poses}) > 32  # many grasps, not one repeated


def test_cylinder_grasps_close_across_its_axis():
    radius = 0.025
    cloud = _cylinder(radius, 0.2)
    poses = _grasps(cloud, seed=5)
    assert np.abs(poses[:, 2, 0]).max() < np.sin(np.radians(2 * FRICTION_DEG)), "closing along the axis"
    on_axis = _closing_points(poses)
    inside = (np.linalg.norm(on_axis[..., :2], axis=-1) < radius) & (np.abs(on_axis[..., 2]) < 0.1)
    assert inside.any(axis=1).all()
    assert (_points_in_open_hand(cloud, poses) == 0).all()
    assert 2 * radius < MAX_OPENING


def test_same_seed_same_grasps_other_seed_other_grasps():
    cloud = _box(np.array([0.02, 0.03, 0.05]))
    assert np.array_equal(_grasps(cloud, n=16, seed=7), _grasps(cloud, n=16, seed=7))
    assert not np.allclose(_grasps(cloud, n=16, seed=7), _grasps(cloud, n=16, seed=8))


@pytest.mark.parametrize("cloud", [_sphere(0.15), np.zeros((1, 3)), np.zeros((5, 3)), np.array([[0.0, 0, 0], [0.5, 0, 0]])],
                         ids=["too-wide", "one-point", "one-point-five-times", "two-far-points"])  # fmt: skip
def test_a_cloud_with_no_graspable_pair_still_gets_n_rigid_grasps(cloud):
    sampler = AntipodalSampler.load()
    encoding = sampler.encode(ObjectObservation("wide", cloud.astype(np.float32)))
    assert not encoding.antipodal
    poses = sampler.sample(encoding, n=10, seed=0).poses
    assert poses.shape == (10, 4, 4) and np.isfinite(poses).all()
    R = poses[:, :3, :3]
    np.testing.assert_allclose(R @ np.swapaxes(R, 1, 2), np.tile(np.eye(3), (10, 1, 1)), atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-9)


def test_collision_counts_match_every_slide_tested_on_its_own():
    from grasp_bench.methods.antipodal.hand import collision_counts, hand_hulls

    rng = np.random.default_rng(0)
    local = rng.uniform([-0.12, -0.05, -0.05], [0.12, 0.05, 0.13], size=(8, 500, 3))
    shifts = np.array([-0.02, -0.01, 0.0, 0.005])
    for clearance in (0.0, 0.004):
        expected = np.zeros((8, 4), dtype=int)
        for j, shift in enumerate(shifts):
            p = local + [0.0, 0.0, shift]
            inside = np.zeros(p.shape[:2], dtype=bool)
            for _, eq in hand_hulls():
                inside |= (p @ eq[:, :3].T + eq[:, 3] <= clearance).all(axis=-1)
            expected[:, j] = inside.sum(axis=1)
        assert expected.sum() > 0
        np.testing.assert_array_equal(collision_counts(local, shifts, clearance), expected)
