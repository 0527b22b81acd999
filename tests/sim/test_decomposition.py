"""The cached V-HACD decomposition (`object_collision="vhacd"`): keys, reuse, geometry, trials."""

import numpy as np
import pytest
import trimesh

from grasp_bench.sim import Reason, SimConfig, SimObject, evaluate_grasps
from grasp_bench.sim import decomposition
from grasp_bench.sim.decomposition import convex_decomposition, convex_pieces, decomposition_key

from .conftest import centred_grasp

VHACD = SimConfig().replace(object_collision="vhacd", vhacd_resolution=20_000)


@pytest.fixture()
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv(decomposition.CACHE_ENV, str(tmp_path))
    return tmp_path / "vhacd"


def _l_shape() -> trimesh.Trimesh:
    """A concave object: two touching 2 x 6 x 2 cm and 4 x 2 x 2 cm boxes forming an L."""
    upright = trimesh.creation.box((0.02, 0.06, 0.02))
    foot = trimesh.creation.box((0.04, 0.02, 0.02))
    foot.apply_translation((0.03, -0.02, 0.0))
    return trimesh.util.concatenate([upright, foot])


def test_key_depends_on_mesh_and_resolution():
    box = trimesh.creation.box((0.04, 0.04, 0.04))
    key = decomposition_key(box.vertices, box.faces, 100_000)
    assert key == decomposition_key(box.vertices.copy(), box.faces.copy(), 100_000)
    assert key != decomposition_key(box.vertices * 1.01, box.faces, 100_000)
    assert key != decomposition_key(box.vertices, box.faces[::-1], 100_000)
    assert key != decomposition_key(box.vertices, box.faces, 200_000)


def test_decomposition_is_cached_and_reused(cache, monkeypatch):
    box = trimesh.creation.box((0.04, 0.04, 0.04))
    path = convex_decomposition(box.vertices, box.faces, 20_000)
    assert path.parent == cache and path.is_file()
    assert sorted(p.name for p in cache.iterdir()) == [path.name]  # no temp files left behind

    def fail(*args, **kwargs):
        raise AssertionError("V-HACD ran again for a cached mesh")

    import pybullet

    monkeypatch.setattr(pybullet, "vhacd", fail)
    assert convex_decomposition(box.vertices, box.faces, 20_000) == path


def test_pieces_stay_near_the_mesh(cache):
    mesh = _l_shape()
    pieces = convex_pieces(convex_decomposition(mesh.vertices, mesh.faces, 20_000))
    assert len(pieces) >= 2  # the concave corner is kept, not filled by one hull
    union = np.concatenate([p.vertices for p in pieces])
    assert np.all(union.min(axis=0) >= mesh.bounds[0] - 2e-3)
    assert np.all(union.max(axis=0) <= mesh.bounds[1] + 2e-3)
    assert sum(p.convex_hull.volume for p in pieces) == pytest.approx(mesh.volume, rel=0.3)


def test_trials_run_on_the_decomposition(cache):
    box = SimObject.from_mesh(trimesh.creation.box((0.04, 0.04, 0.04)), mass=0.05, name="box")
    far = centred_grasp((0.0, 0.0, 0.15))
    reasons = [v.reason for v in evaluate_grasps(box, np.stack([centred_grasp(), far]), VHACD, workers=1)]
    assert reasons == [Reason.SUCCESS, Reason.NOTHING_BETWEEN_FINGERS]
    assert len(list(cache.iterdir())) == 1


def test_object_collision_is_validated():
    with pytest.raises(ValueError, match="object_collision"):
        SimConfig(object_collision="hull")
    with pytest.raises(ValueError, match="vhacd_resolution"):
        SimConfig(vhacd_resolution=100)


def test_coacd_decomposition_is_cached_and_grasped(cache):
    """CoACD (the `coacd` extra) cuts the L into convex pieces, caches them, and a 4 cm cube
    decomposed by it is held like the exact mesh."""
    pytest.importorskip("coacd")
    from grasp_bench.sim.decomposition import coacd_decomposition

    l_shape = _l_shape()
    path = coacd_decomposition(l_shape.vertices, l_shape.faces, 0.05)
    pieces = convex_pieces(path)
    assert len(pieces) >= 2 and path.parent == cache
    assert coacd_decomposition(l_shape.vertices, l_shape.faces, 0.05) == path  # reused
    assert coacd_decomposition(l_shape.vertices, l_shape.faces, 0.1) != path
    np.testing.assert_allclose(sum(p.volume for p in pieces), l_shape.volume, rtol=0.2)
    cube = SimObject.from_mesh(trimesh.creation.box((0.04, 0.04, 0.04)), mass=0.05)
    config = SimConfig().replace(object_collision="coacd")
    assert [v.reason for v in evaluate_grasps(cube, centred_grasp()[None], config,
                                              workers=1)] == [Reason.SUCCESS]
