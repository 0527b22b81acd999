"""Procedural families, antipodal candidates and observations (no simulator)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from grasp_bench.bench.data.antipodal import antipodal_candidates, chord_grasps, sample_chords
from grasp_bench.bench.data.real import REAL_OBJECTS, load_real_mesh
from grasp_bench.bench.data.shapes import FAMILIES, ID_FAMILIES, OOD_FAMILIES, make_object
from grasp_bench.bench.data.views import (
    fibonacci_sphere,
    observed_grasps,
    render_view,
    sdf_samples,
)
from grasp_bench.bench.data.manifest import ID_CATEGORIES, OOD_CATEGORIES
from grasp_bench.sim.gripper import GRASP_CENTER_Z, MAX_OPENING


def test_families_cover_the_categories() -> None:
    assert set(ID_FAMILIES) == set(ID_CATEGORIES) and set(OOD_FAMILIES) == set(OOD_CATEGORIES)


@pytest.mark.parametrize("category", sorted(FAMILIES))
def test_family_is_a_watertight_varied_solid(category: str) -> None:
    a = make_object(category, np.random.default_rng(0))
    b = make_object(category, np.random.default_rng(1))
    again = make_object(category, np.random.default_rng(0))
    for m in (a, b):
        assert m.is_watertight and m.volume > 0
        assert 0.02 < m.extents.max() < 0.4
        assert len(sample_chords(m, 64, np.random.default_rng(2))[0]) > 0  # fits the hand
    assert np.array_equal(a.vertices, again.vertices)
    assert not np.allclose(a.extents, b.extents)
    assert len(a.faces) > 12  # never a bare box


def test_real_objects_are_watertight_and_sized() -> None:
    for obj in REAL_OBJECTS[:3]:
        m = load_real_mesh(obj)
        assert m.is_watertight and np.isclose(m.extents.max(), obj.size)


def test_antipodal_geometry() -> None:
    mesh = trimesh.creation.box((0.05, 0.2, 0.2))
    rng = np.random.default_rng(0)
    a, b = sample_chords(mesh, 200, rng)
    width = np.linalg.norm(b - a, axis=1)
    assert len(a) > 0 and width.max() <= MAX_OPENING + 1e-9
    assert np.allclose(width, 0.05, atol=1e-4)  # only the thin axis fits
    T = chord_grasps(a, b, 6, rng)
    R = T[:, :3, :3]
    assert np.allclose(R @ R.transpose(0, 2, 1), np.eye(3), atol=1e-9)
    assert np.allclose(np.linalg.det(R), 1.0)
    centre = T[:, :3, 3] + GRASP_CENTER_Z * T[:, :3, 2]
    assert np.allclose(centre, np.repeat(0.5 * (a + b), 6, axis=0))
    chord = np.repeat((b - a) / width[:, None], 6, axis=0)
    assert np.allclose(np.abs(np.einsum("ni,ni->n", T[:, :3, 0], chord)), 1.0)
    g1 = antipodal_candidates(mesh, 60, np.random.default_rng(5))
    g2 = antipodal_candidates(mesh, 60, np.random.default_rng(5))
    assert len(g1) == 60 and np.array_equal(g1, g2)


def test_sdf_sign_and_views() -> None:
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.05)
    pts, values = sdf_samples(sphere, 400, np.random.default_rng(0))
    expected = np.linalg.norm(pts, axis=1) - 0.05
    assert np.allclose(values, expected, atol=2e-3)  # negative inside
    dirs = fibonacci_sphere(16)
    assert np.allclose(np.linalg.norm(dirs, axis=1), 1.0) and abs(dirs.mean(0)).max() < 0.1
    seen = render_view(sphere, np.array([0.0, 0.0, 1.0]), resolution=24)
    assert len(seen) > 100 and (seen[:, 2] > -0.01).all()  # only the near hemisphere
    down = np.eye(4)  # approach -z from above: centre at the top of the sphere
    down[:3, :3] = np.diag([1.0, -1.0, -1.0])
    down[:3, 3] = [0.0, 0.0, 0.05 + GRASP_CENTER_Z - 0.01]
    up = down.copy()
    up[:3, :3] = np.eye(3)
    up[:3, 3] = [0.0, 0.0, -0.05 - GRASP_CENTER_Z + 0.01]
    assert observed_grasps(np.stack([down, up]), seen).tolist() == [True, False]
