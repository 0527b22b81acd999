"""The principal frame under resampling: fresh surface samples of every embedded object, in random
rotations, give the same object frame up to what `frame_ambiguity` flags (and training draws at
random) or a real symmetry of the object; and the training draws cover the flagged ambiguity
while leaving a well-determined frame alone."""

import numpy as np
import pytest
import torch
import trimesh
from scipy.spatial.transform import Rotation

from grasp_bench.bench.data.manifest import load_manifest
from grasp_bench.methods.common.object_frame import frame_ambiguity, principal_frame

SAMPLES = 3  # fresh 1024-point clouds per object
TOLERANCE = np.cos(np.radians(15.0))  # axes within 15 degrees count as the same


def _allowed(D: np.ndarray, signs: np.ndarray, pairs: np.ndarray) -> bool:
    """Whether D = F_a^T F_b (two frames of one object, in its own coordinates) lies within the
    ambiguity flagged for either sample: sign flips of flagged axes, turns within flagged pairs."""
    if pairs.all():
        return True
    if pairs[0]:  # e1, e2 may turn about e3; e3 flips only with an e1 or e2 sign flip
        return abs(D[2, 2]) >= TOLERANCE and (D[2, 2] > 0 or signs.any())
    if pairs[1]:  # e2, e3 may turn about e1
        return abs(D[0, 0]) >= TOLERANCE and (D[0, 0] > 0 or signs[0])
    diagonal = np.diag(D)
    return np.abs(diagonal).min() >= TOLERANCE and all(diagonal[i] > 0 or signs[i] for i in (0, 1))


def _is_symmetry(mesh: trimesh.Trimesh, Q: np.ndarray) -> bool:
    """Whether turning the mesh by Q about its centroid maps its surface onto itself (to 3 % of
    its size): then two frames related by Q are the same frame of the object."""
    points, _ = trimesh.sample.sample_surface(mesh, 2000, seed=7)
    centre = mesh.centroid
    _, distance, _ = trimesh.proximity.closest_point(mesh, (points - centre) @ Q.T + centre)
    return float(distance.max()) < 0.03 * float(mesh.extents.max())


def _embedded_objects() -> list[tuple[str, str]]:
    manifest = load_manifest()
    return [(split, path.stem) for split in manifest.split_names() for path in manifest.files(split)]


@pytest.fixture(scope="module")
def meshes() -> dict[str, trimesh.Trimesh]:
    """Every embedded object's mesh (scaled to metres), by grasp-file stem."""
    manifest = load_manifest()
    return {g.path.stem: g.mesh() for split in manifest.split_names()
            for g in manifest.open(split, load_extras=False)}


@pytest.mark.parametrize(("split", "stem"), _embedded_objects())
def test_fresh_samples_give_the_same_frame(meshes, split, stem):
    mesh = meshes[stem]
    frames, flags = [], []
    for k in range(SAMPLES):
        points, _ = trimesh.sample.sample_surface(mesh, 1024, seed=100 + k)
        R = Rotation.random(random_state=k).as_matrix()
        cloud = torch.as_tensor((points - points.mean(0)) @ R.T)[None]
        frames.append(R.T @ principal_frame(cloud)[0].numpy())  # back in the object's coordinates
        ambiguity = frame_ambiguity(cloud)
        flags.append((ambiguity.signs[0].numpy(), ambiguity.pairs[0].numpy()))
    for a in range(SAMPLES):
        for b in range(a + 1, SAMPLES):
            D = frames[a].T @ frames[b]
            signs, pairs = flags[a][0] | flags[b][0], flags[a][1] | flags[b][1]
            assert _allowed(D, signs, pairs) or _is_symmetry(mesh, frames[b] @ frames[a].T), (
                f"{stem}: samples {a} and {b} disagree by "
                f"{np.degrees(Rotation.from_matrix(D).magnitude()):.0f} degrees "
                f"(flagged signs {signs}, pairs {pairs})")


def _box_cloud(extents: tuple[float, float, float], n: int = 1024, seed: int = 0) -> torch.Tensor:
    points, _ = trimesh.sample.sample_surface(trimesh.creation.box(extents), n, seed=seed)
    return torch.as_tensor(points - points.mean(0))[None]


def test_training_draws_cover_the_flagged_ambiguity():
    """A 12 x 6 x 1 cm box: distinct extents, no skew. Its axes are determined, their signs are
    not; training draws flip e1 and e2 at random and never turn the axes."""
    cloud = _box_cloud((0.12, 0.06, 0.01))
    ambiguity = frame_ambiguity(cloud)
    assert ambiguity.signs.all() and not ambiguity.pairs.any()
    deterministic = principal_frame(cloud)[0]
    torch.manual_seed(0)
    draws = torch.stack([principal_frame(cloud, randomise_ambiguous=True)[0] for _ in range(40)])
    relative = deterministic.T @ draws  # (40, 3, 3): diag(+-1, +-1, +-1) each
    torch.testing.assert_close(relative.abs(), torch.eye(3, dtype=relative.dtype).expand(40, 3, 3),
                               atol=1e-9, rtol=0)
    assert {tuple(np.sign(np.diag(r)).astype(int)) for r in relative.numpy()} == {
        (1, 1, 1), (-1, 1, -1), (1, -1, -1), (-1, -1, 1)}


def test_training_draws_turn_a_round_cross_section():
    """A 12 x 5 x 5 cm box: e2, e3 (the square cross-section) are flagged and turned at random
    about e1, which stays put."""
    cloud = _box_cloud((0.12, 0.05, 0.05))
    assert frame_ambiguity(cloud).pairs[0].tolist() == [False, True]
    torch.manual_seed(1)
    draws = torch.stack([principal_frame(cloud, randomise_ambiguous=True)[0] for _ in range(40)])
    e1 = principal_frame(cloud)[0][:, 0]
    assert (draws[:, :, 0] @ e1).abs().min() > 1 - 1e-9
    turn = np.degrees(np.arccos(np.clip(np.abs((draws[:, :, 1] @ draws[0, :, 1]).numpy()), 0, 1)))
    assert turn.max() > 60  # spread over the pair's circle, not the deterministic axes


def test_a_well_determined_frame_is_never_randomised():
    x = np.random.default_rng(0).exponential(1.0, size=(2000, 3)) * np.array([3.0, 1.5, 0.5])
    cloud = torch.as_tensor(x - x.mean(0))[None]
    ambiguity = frame_ambiguity(cloud)
    assert not ambiguity.signs.any() and not ambiguity.pairs.any()
    torch.manual_seed(0)
    for _ in range(10):
        torch.testing.assert_close(principal_frame(cloud, randomise_ambiguous=True), principal_frame(cloud))


def test_training_draws_are_seeded_by_the_global_generator():
    cloud = _box_cloud((0.05, 0.05, 0.05))
    torch.manual_seed(3)
    first = principal_frame(cloud.expand(4, -1, -1), randomise_ambiguous=True)
    torch.manual_seed(3)
    torch.testing.assert_close(principal_frame(cloud.expand(4, -1, -1), randomise_ambiguous=True), first)
