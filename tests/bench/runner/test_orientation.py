"""Objects in any orientation: the seeded rotation, the rotated view, the grasps mapped back."""

import os
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from grasp_bench.bench.core.interface import ObjectObservation
from grasp_bench.bench.runner.orientation import (
    grasps_to_object_frame,
    object_rotation,
    presentation_rotation,
    rotate_observation,
)
from grasp_bench.methods.prior import PriorSampler


def test_the_rotation_depends_on_object_and_seed_only_and_is_the_same_in_another_process():
    R = object_rotation("Mug_10f6", 3)
    assert R.dtype == np.float64 and R.shape == (3, 3)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    assert np.array_equal(R, object_rotation("Mug_10f6", 3))
    code = ("from grasp_bench.bench.runner.orientation import object_rotation; "
            "print(object_rotation('Mug_10f6', 3).tobytes().hex())")
    for hashseed in ("0", "12345"):  # str hashing differs per process; the rotation must not
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                             env={**os.environ, "PYTHONHASHSEED": hashseed})
        assert bytes.fromhex(out.stdout.strip()) == R.tobytes()


def test_distinct_objects_and_seeds_give_distinct_rotations_spread_over_so3():
    rotations = {(o, s): object_rotation(o, s) for o in ("a", "b", "ab", "Mug") for s in range(50)}
    flat = np.stack([R.ravel() for R in rotations.values()])
    assert len(np.unique(flat.round(12), axis=0)) == len(rotations)
    # Haar measure: the mean rotation matrix is 0 and the angle's mean is pi/2 + 2/pi.
    assert np.abs(flat.mean(axis=0)).max() < 0.1
    angles = Rotation.from_matrix(np.stack(list(rotations.values()))).magnitude()
    assert angles.mean() == pytest.approx(np.pi / 2 + 2 / np.pi, abs=0.1)
    assert np.array_equal(presentation_rotation("canonical", "a", 0), np.eye(3))
    assert np.array_equal(presentation_rotation("random", "a", 0), rotations[("a", 0)])
    with pytest.raises(ValueError, match="random or canonical"):
        presentation_rotation("upright", "a", 0)


def test_rotated_view_matches_scipy_and_grasps_map_back_exactly():
    R = object_rotation("box", 7)
    rot = Rotation.from_matrix(R)
    cloud = np.random.default_rng(0).normal(scale=0.05, size=(64, 3)).astype(np.float32)
    positives = PriorSampler.load().sample(np.zeros(3), n=9, seed=1).poses  # random poses
    seen = rotate_observation(ObjectObservation("box", cloud, positives), R)
    assert seen.cloud.dtype == np.float32 and seen.object_id == "box"
    np.testing.assert_allclose(seen.cloud, rot.apply(cloud.astype(np.float64)), atol=1e-7)
    # The reference grasps are the same grasps on the rotated object (scipy composes them).
    np.testing.assert_allclose(seen.reference_grasps[:, :3, :3],
                               (rot * Rotation.from_matrix(positives[:, :3, :3])).as_matrix(), atol=1e-12)
    np.testing.assert_allclose(seen.reference_grasps[:, :3, 3], rot.apply(positives[:, :3, 3]), atol=1e-12)
    back = grasps_to_object_frame(seen.reference_grasps, R)
    assert back.dtype == np.float64
    np.testing.assert_allclose(back, positives, rtol=0, atol=1e-15)
    assert rotate_observation(ObjectObservation("box", cloud), R).reference_grasps is None
    bad = np.full((1, 4, 4), np.nan)
    assert np.isnan(grasps_to_object_frame(bad, R)).all()  # still rejected by the simulator
    with pytest.raises(ValueError, match=r"\(3, 3\)"):
        grasps_to_object_frame(positives, np.eye(4))


def test_the_module_imports_without_torch_or_the_simulator():
    code = ("import sys; import grasp_bench.bench.runner.orientation; "
            "print(sorted(m for m in ('torch', 'pybullet', 'grasp_bench.sim') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
