"""The object code the trunk reads (`methods.common.object_frame`): moments and the principal
frame against float64 references (numpy/scipy), equivariance of the plain context, invariance
of the principal one, and descriptors that tell objects apart."""

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from grasp_bench.bench.data.manifest import load_manifest
from grasp_bench.methods.common.frame import to_frame
from grasp_bench.methods.common.object_frame import (
    context_dim,
    object_context,
    principal_frame,
    second_moment,
)
from grasp_bench.methods.graspmf.config import ModelConfig
from grasp_bench.methods.graspmf.model import GraspMFNet

ROTATIONS = Rotation.random(3, random_state=7).as_matrix()


@pytest.fixture(scope="module")
def clouds() -> dict[str, torch.Tensor]:
    """Four embedded `id` objects' clouds, re-centred, in the x8 frame, float64."""
    out = {}
    for g in load_manifest().open("id")[:4]:
        c = torch.as_tensor(g.extras["cloud/points"], dtype=torch.float64)
        out[g.object_id] = to_frame(c, c.mean(0), 8.0)
    return out


def _skewed_cloud(n: int = 400, seed: int = 0) -> torch.Tensor:
    """Distinct extents on every axis and a non-zero third moment along each: a well-defined frame."""
    x = np.random.default_rng(seed).exponential(1.0, size=(n, 3)) * np.array([3.0, 1.5, 0.5])
    return torch.as_tensor(x - x.mean(0))


def test_second_moment_and_frame_match_numpy():
    x = _skewed_cloud()
    M = second_moment(x[None])[0].numpy()
    np.testing.assert_allclose(M, np.cov(x.numpy().T, bias=True), atol=1e-12)
    F = principal_frame(x[None])[0].numpy()
    np.testing.assert_allclose(F.T @ F, np.eye(3), atol=1e-12)
    assert np.linalg.det(F) == pytest.approx(1.0)
    values, vectors = np.linalg.eigh(M)
    for i in range(2):  # largest axes first, each the eigenvector up to the third-moment sign
        v = vectors[:, 2 - i]
        v = v * np.sign(np.mean((x.numpy() @ v) ** 3))
        np.testing.assert_allclose(F[:, i], v, atol=1e-9)


@pytest.mark.parametrize("R", ROTATIONS)
def test_principal_frame_rotates_with_the_cloud(R):
    x = _skewed_cloud()
    Rt = torch.as_tensor(R)
    F, F_rot = principal_frame(torch.stack((x, x @ Rt.T)))
    np.testing.assert_allclose(F_rot.numpy(), R @ F.numpy(), atol=1e-9)


def test_frame_batch_shapes_and_dtype():
    x = _skewed_cloud().float()
    F = principal_frame(x.expand(5, -1, -1))
    assert F.shape == (5, 3, 3) and F.dtype == torch.float32
    assert not F.requires_grad


def _context(net: GraspMFNet, cloud: torch.Tensor, frame: str):
    cloud = cloud.float()[None]
    with torch.no_grad():
        return object_context(net.encoder(cloud), cloud, frame)


@pytest.mark.parametrize("R", ROTATIONS)
def test_plain_context_rotates_with_the_cloud(clouds, R):
    torch.manual_seed(0)
    net = GraspMFNet(ModelConfig(frame="none"))
    cloud = next(iter(clouds.values()))
    z, F = _context(net, cloud, "none")
    z_rot, _ = _context(net, cloud @ torch.as_tensor(R).T, "none")
    C = net.config.encoder.out_channels
    assert F is None and z.shape == (1, context_dim(C, "none"))
    V, M = z[0, : 3 * C].reshape(C, 3).double().numpy(), z[0, 3 * C :].reshape(3, 3).double().numpy()
    V_rot, M_rot = z_rot[0, : 3 * C].reshape(C, 3).numpy(), z_rot[0, 3 * C :].reshape(3, 3).numpy()
    assert np.sqrt(np.mean(V**2)) == pytest.approx(1.0, rel=1e-4)  # unit RMS, not the raw ~1e-4
    np.testing.assert_allclose(V_rot, V @ R.T, atol=2e-3)
    np.testing.assert_allclose(M_rot, R @ M @ R.T, atol=1e-4)


def test_principal_context_is_invariant_and_tells_objects_apart(clouds):
    """Same object in other orientations: the same code (its frame rotates instead); other
    objects: codes far apart. Singular values of [unit vectors; M] are non-degenerate."""
    torch.manual_seed(0)
    net = GraspMFNet(ModelConfig(frame="principal"))
    codes = {}
    for name, cloud in clouds.items():
        codes[name] = [_context(net, cloud @ torch.as_tensor(R).T, "principal")[0][0] for R in ROTATIONS]
        z_plain = _context(net, cloud, "none")[0][0]
        C = net.config.encoder.out_channels
        stacked = torch.cat((z_plain[: 3 * C].reshape(C, 3), z_plain[3 * C :].reshape(3, 3) / z_plain[3 * C :].norm()))
        sv = torch.linalg.svdvals(stacked.double())
        assert sv[-1] / sv[0] > 1e-2, (name, sv)
    within = max(float((a - b).norm()) for zs in codes.values() for a in zs for b in zs)
    between = min(float((codes[a][0] - codes[b][0]).norm()) for a in codes for b in codes if a < b)
    assert between > 5 * within, (between, within)
