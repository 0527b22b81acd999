"""The decimated collision mesh (`object_collision="decimated"`): face budget, the surface-distance
bound against an analytic reference, the fallback to the exact mesh, the cache, and trials."""

import numpy as np
import pytest
import trimesh

from grasp_bench.bench.cli import main
from grasp_bench.sim import Reason, SimConfig, SimObject, evaluate_grasps
from grasp_bench.sim import decomposition
from grasp_bench.sim.decomposition import decimated_mesh, hausdorff_distance

from .conftest import centred_grasp

RADIUS = 0.03


@pytest.fixture()
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv(decomposition.CACHE_ENV, str(tmp_path))
    return tmp_path / "vhacd"


@pytest.fixture(scope="module")
def sphere() -> trimesh.Trimesh:
    """A 3 cm radius icosphere of 5120 faces: its true surface is known exactly."""
    return trimesh.creation.icosphere(subdivisions=4, radius=RADIUS)


def test_decimation_meets_the_budget_and_the_distance_bound(cache, sphere):
    vertices, faces = decimated_mesh(sphere.vertices, sphere.faces, 500, 0.002)
    assert len(faces) <= 1000  # the budget, or once doubled to meet the bound
    simple = trimesh.Trimesh(vertices, faces, process=False)
    # Independent reference: the exact sphere. Every point of the decimated surface lies within
    # the bound of it, and every point of it within the bound of the decimated surface.
    points, _ = trimesh.sample.sample_surface(simple, 20_000, seed=1)
    assert np.abs(np.linalg.norm(points, axis=1) - RADIUS).max() <= 0.002
    rng = np.random.default_rng(2)
    directions = rng.normal(size=(5000, 3))
    on_sphere = RADIUS * directions / np.linalg.norm(directions, axis=1, keepdims=True)
    _, distance, _ = trimesh.proximity.closest_point(simple, on_sphere)
    assert distance.max() <= 0.002


def test_a_tight_bound_doubles_the_budget_until_it_holds(cache, sphere):
    loose = decimated_mesh(sphere.vertices, sphere.faces, 200, 0.01)[1]
    tight = decimated_mesh(sphere.vertices, sphere.faces, 200, 0.0005)[1]
    assert len(loose) <= 200 < len(tight)
    assert hausdorff_distance(sphere, trimesh.Trimesh(*decimated_mesh(
        sphere.vertices, sphere.faces, 200, 0.0005), process=False)) <= 0.0005


def test_an_unreachable_bound_keeps_the_exact_mesh(cache, sphere):
    vertices, faces = decimated_mesh(sphere.vertices, sphere.faces, 100, 1e-9)
    np.testing.assert_array_equal(vertices, sphere.vertices)
    np.testing.assert_array_equal(faces, sphere.faces)


def test_a_mesh_within_the_budget_is_used_as_it_is(cache):
    box = trimesh.creation.box((0.04, 0.04, 0.04))
    vertices, faces = decimated_mesh(box.vertices, box.faces, 1000, 0.001)
    np.testing.assert_array_equal(faces, box.faces)
    assert not cache.exists()  # nothing to cache


def test_decimation_is_cached_keyed_by_settings_and_deterministic(cache, sphere, monkeypatch):
    first = decimated_mesh(sphere.vertices, sphere.faces, 400, 0.003)
    files = sorted(p.name for p in cache.iterdir())
    assert len(files) == 1 and files[0].endswith(".npz")  # no temporary files left behind
    decimated_mesh(sphere.vertices, sphere.faces, 800, 0.003)
    decimated_mesh(sphere.vertices, sphere.faces, 400, 0.004)
    assert len(list(cache.iterdir())) == 3  # budget and bound are both in the key

    def fail(*args, **kwargs):
        raise AssertionError("decimated again although cached")

    monkeypatch.setattr(trimesh.Trimesh, "simplify_quadric_decimation", fail)
    again = decimated_mesh(sphere.vertices, sphere.faces, 400, 0.003)
    np.testing.assert_array_equal(again[0], first[0])
    monkeypatch.undo()
    for path in cache.iterdir():
        path.unlink()
    fresh = decimated_mesh(sphere.vertices, sphere.faces, 400, 0.003)
    np.testing.assert_array_equal(fresh[0], first[0])
    np.testing.assert_array_equal(fresh[1], first[1])


def test_trials_run_on_the_decimated_mesh(cache, sphere):
    """A 3 cm ball held across its centre, and missed from 15 cm away, as with the exact mesh."""
    ball = SimObject.from_mesh(sphere, mass=0.05, name="ball")
    grasps = np.stack([centred_grasp(), centred_grasp((0.0, 0.0, 0.15))])
    config = SimConfig(object_collision="decimated", decimation_faces=500,
                       decimation_max_distance=0.002)
    reasons = [v.reason for v in evaluate_grasps(ball, grasps, config, workers=1)]
    assert reasons == [Reason.SUCCESS, Reason.NOTHING_BETWEEN_FINGERS]
    assert [v.reason for v in evaluate_grasps(ball, grasps, SimConfig(), workers=1)] == reasons
    assert len(list(cache.iterdir())) == 1


def test_decimation_settings_are_validated():
    with pytest.raises(ValueError, match="decimation_faces"):
        SimConfig(decimation_faces=2)
    with pytest.raises(ValueError, match="decimation_max_distance"):
        SimConfig(decimation_max_distance=0.0)


def test_evaluate_refuses_one_setting_given_twice(tmp_path, capsys):
    mesh_path, grasps_path = tmp_path / "box.obj", tmp_path / "grasps.npy"
    trimesh.creation.box((0.04, 0.04, 0.04)).export(mesh_path)
    np.save(grasps_path, np.stack([centred_grasp()]))
    code = main(["evaluate", "--mesh", str(mesh_path), "--poses", str(grasps_path),
                 "--object-collision", "vhacd", "--sim", "object_collision=decimated"])
    assert code != 0
    assert "object_collision" in capsys.readouterr().err
