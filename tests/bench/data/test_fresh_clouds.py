"""Training items and sweep jobs see fresh surface samples, never one stored point set: a dataset
that fed the same points again (as permuting one stored cloud does) fails here."""

import numpy as np
import pytest
import torch
import trimesh

from grasp_bench.bench.data import load_manifest
from grasp_bench.bench.data.torch_dataset import GraspDataset
from grasp_bench.bench.data.views import visible_points


@pytest.fixture(scope="module")
def dataset() -> GraspDataset:
    return GraspDataset(None, "train", n_grasps=4, n_points=512, n_sdf=16, rotate=False, seed=3)


def _object_frame(item: dict) -> np.ndarray:
    """The item's cloud back in the object frame (rotate=False: x + c)."""
    return (item["cloud"].double() + item["centroid"].double()).numpy()


def _shared_points(a: np.ndarray, b: np.ndarray) -> float:
    """Share of the points of `a` that also stand in `b` (to 1e-6 m)."""
    keys = {tuple(p) for p in np.round(b, 6)}
    return float(np.mean([tuple(p) in keys for p in np.round(a, 6)]))


def test_every_item_draws_a_fresh_sample_of_the_surface(dataset):
    index = next(i for i, g in enumerate(dataset.files) if g.object_id.startswith("CellPhone_00"))
    stored = dataset.files[index].extras["cloud/points"]
    clouds = []
    for epoch in range(3):
        dataset.set_epoch(epoch)
        clouds.append(_object_frame(dataset[index]))
    for k, cloud in enumerate(clouds):
        assert _shared_points(cloud, stored) < 0.01  # not the stored point set
        for other in clouds[k + 1:]:
            assert _shared_points(cloud, other) < 0.01  # nor the same fresh set again
        _, distance, _ = trimesh.proximity.closest_point(dataset.meshes[index], cloud)
        assert distance.max() < 1e-5  # on the object's surface


def test_an_item_is_a_function_of_seed_epoch_and_index(dataset):
    dataset.set_epoch(5)
    first = dataset[2]
    again = GraspDataset(None, "train", n_grasps=4, n_points=512, n_sdf=16, rotate=False, seed=3)
    again.set_epoch(5)
    assert torch.equal(again[2]["cloud"], first["cloud"])
    assert torch.equal(again[2]["grasps"], first["grasps"])


def test_partial_items_are_fresh_single_views():
    partial = GraspDataset(None, "train", n_grasps=4, n_points=1024, n_sdf=16, rotate=False,
                           observation="partial", seed=0)
    index = next(i for i, g in enumerate(partial.files) if g.object_id.startswith("Book_00"))
    views = []
    for epoch in range(2):
        partial.set_epoch(epoch)
        views.append(_object_frame(partial[index]))
    assert views[0].shape == (1024, 3)
    assert _shared_points(views[0], views[1]) < 0.05
    # One side of the book: a view leaves much of the surface unseen, a full sample none of it.
    mesh = partial.meshes[index]
    probe = trimesh.sample.sample_surface(mesh, 500, seed=1)[0]
    full = trimesh.sample.sample_surface(mesh, 1024, seed=2)[0]
    seen = {}
    for name, cloud in (("view", views[0]), ("full", full)):
        seen[name] = (np.linalg.norm(probe[:, None] - cloud[None], axis=-1).min(axis=1) < 0.01).mean()
    assert seen["view"] < 0.75 < 0.85 < seen["full"], seen


def test_visible_points_of_a_book_face_the_camera():
    mesh = next(g for g in load_manifest().open("train", load_extras=False)
                if g.object_id.startswith("Book_00")).mesh()
    points, faces = trimesh.sample.sample_surface(mesh, 4096, seed=0)
    direction = np.array([0.3, -0.4, 0.866]) / np.linalg.norm([0.3, -0.4, 0.866])
    seen = visible_points(points, direction)
    assert np.mean(mesh.face_normals[faces[seen]] @ direction < -0.05) < 0.03


def test_visible_points_of_a_sphere_face_the_camera():
    """Hidden-point removal on a sphere: the camera far along +z sees the upper cap, not the
    lower half."""
    points, _ = trimesh.sample.sample_surface(trimesh.creation.icosphere(4, radius=0.05), 4000, seed=0)
    direction = np.array([0.0, 0.0, 1.0])
    seen = points[visible_points(points, direction)]
    assert len(seen) > 0.3 * len(points) * 0.5  # a good part of the visible half
    assert (seen @ direction).min() > -0.005  # nothing from the far side
    assert len(visible_points(points, -direction)) > 0


def test_the_embedded_dataset_has_meshes_for_every_training_object():
    manifest = load_manifest()
    assert all(g.mesh_file.is_file() for g in manifest.open("train", load_extras=False))
