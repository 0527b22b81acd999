"""The principal frame under resampling, over every embedded object: fresh surface samples in
random rotations give the same object frame up to what `frame_ambiguity` flags or a real
symmetry of the object, and the frames of fresh training samples cover every frame a fresh test
sample gives (so training on fresh samples trains over the ambiguity)."""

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


TRAINING_SAMPLES = 24  # fresh samples standing in for an object's training items


@pytest.mark.parametrize(("split", "stem"), _embedded_objects())
def test_training_samples_cover_every_frame_a_test_sample_gives(meshes, split, stem):
    """The ambiguity is trained over by the data: a fresh test sample's frame (another seed,
    another rotation) is that of one of the object's fresh training samples, up to a real
    symmetry: within 15 degrees, or turned within an axis pair flagged as ambiguous (a continuum
    the training samples spread over, which a finite set covers only coarsely), with the same
    axis signs. Sign flips are discrete: a flip a test sample can show, training samples show."""
    mesh = meshes[stem]

    def frame(seed: int) -> tuple[np.ndarray, np.ndarray]:
        points, _ = trimesh.sample.sample_surface(mesh, 1024, seed=seed)
        R = Rotation.random(random_state=seed).as_matrix()
        cloud = torch.as_tensor((points - points.mean(0)) @ R.T)[None]
        return R.T @ principal_frame(cloud)[0].numpy(), frame_ambiguity(cloud).pairs[0].numpy()

    training = [frame(1000 + k) for k in range(TRAINING_SAMPLES)]
    for seed in (0, 1):
        test, pairs = frame(seed)

        def covered(F: np.ndarray, train_pairs: np.ndarray) -> bool:
            D = F.T @ test
            angle = np.degrees(Rotation.from_matrix(D).magnitude())
            return angle <= 15.0 or _allowed(D, np.zeros(2, dtype=bool), pairs | train_pairs)

        assert any(covered(F, p) for F, p in training) or any(
            _is_symmetry(mesh, test @ F.T) for F, _ in training), (
            f"{stem}: test sample {seed} has a frame no training sample has")
