"""Lie-group core against scipy (float64), including angles near 0 and near pi."""

import numpy as np
import pytest
import torch
from scipy import stats
from scipy.spatial.transform import Rotation

from grasp_bench.bench.core import lie

RNG = np.random.default_rng(0)


def _axes(n: int) -> np.ndarray:
    a = RNG.normal(size=(n, 3))
    return a / np.linalg.norm(a, axis=1, keepdims=True)


def _hard_rotvecs() -> np.ndarray:
    """Rotation vectors at generic angles and within 1e-6 of 0 and of pi."""
    angles = np.concatenate(
        [
            RNG.uniform(0, np.pi, 64),
            [0.0, 1e-12, 1e-9, 1e-7, 1e-6, 5e-4, 1e-3, 2e-3],
            np.pi - np.array([1e-6, 1e-7, 1e-9, 1e-4, 1e-3, 1e-2, 0.0]),
        ]
    )
    return _axes(len(angles)) * angles[:, None]


def _geodesic(Ra: np.ndarray, Rb: np.ndarray) -> np.ndarray:
    return Rotation.from_matrix(np.swapaxes(Ra, -1, -2) @ Rb).magnitude()


def test_hat_vee_roundtrip_and_cross_product():
    v, w = torch.randn(5, 7, 3, dtype=torch.float64), torch.randn(5, 7, 3, dtype=torch.float64)
    assert lie.hat(v).shape == (5, 7, 3, 3)
    torch.testing.assert_close(lie.vee(lie.hat(v)), v)
    torch.testing.assert_close((lie.hat(v) @ w[..., None])[..., 0], torch.linalg.cross(v, w))


def test_exp_matches_scipy():
    v = _hard_rotvecs()
    R = lie.so3_exp(torch.from_numpy(v)).numpy()
    np.testing.assert_allclose(R, Rotation.from_rotvec(v).as_matrix(), atol=1e-12)


def test_log_matches_scipy_up_to_the_sign_ambiguity_at_pi():
    v = _hard_rotvecs()
    R = Rotation.from_rotvec(v).as_matrix()
    log = lie.so3_log(torch.from_numpy(R)).numpy()
    ref = Rotation.from_matrix(R).as_rotvec()
    angle = np.linalg.norm(ref, axis=1)
    generic = angle < np.pi - 1e-5
    np.testing.assert_allclose(log[generic], ref[generic], atol=1e-9)
    # Near pi, v and the antipodal -v (pi - angle away) are both valid; compare rotations.
    np.testing.assert_allclose(np.linalg.norm(log, axis=1), angle, atol=1e-9)
    np.testing.assert_allclose(Rotation.from_rotvec(log).as_matrix(), R, atol=1e-9)


def test_log_exp_round_trips():
    v = _hard_rotvecs()
    R = torch.from_numpy(Rotation.from_rotvec(v).as_matrix())
    np.testing.assert_allclose(lie.so3_exp(lie.so3_log(R)).numpy(), R.numpy(), atol=1e-12)
    inside = np.linalg.norm(v, axis=1) < np.pi - 1e-5
    vt = torch.from_numpy(v[inside])
    np.testing.assert_allclose(lie.so3_log(lie.so3_exp(vt)).numpy(), v[inside], atol=1e-9)


def test_float32_accuracy_near_pi_and_zero():
    v = _hard_rotvecs()
    R32 = torch.from_numpy(Rotation.from_rotvec(v).as_matrix()).float()
    back = lie.so3_exp(lie.so3_log(R32)).double().numpy()
    assert _geodesic(back, R32.double().numpy()).max() < 1e-5
    assert lie.so3_log(R32).dtype == torch.float32


def test_antipodal_rotations_are_pi_apart():
    R = lie.random_so3(32, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    axis = torch.from_numpy(_axes(32))
    R_flip = R @ lie.so3_exp(np.pi * axis)
    d = lie.pose_distance(R, torch.zeros(32, 3), R_flip, torch.zeros(32, 3))
    np.testing.assert_allclose(d.numpy(), np.pi, atol=1e-9)


def test_batch_shapes_broadcast():
    R = lie.random_so3(12, dtype=torch.float64).reshape(3, 4, 3, 3)
    assert lie.so3_log(R).shape == (3, 4, 3)
    assert lie.matrix_to_quaternion(R).shape == (3, 4, 4)
    cost = lie.pose_distance(R[0][:, None], torch.zeros(4, 1, 3), R[1][None], torch.ones(1, 4, 3))
    assert cost.shape == (4, 4)
    ref = _geodesic(R[0].numpy()[:, None], R[1].numpy()[None]) + 0.1 * np.sqrt(3)
    np.testing.assert_allclose(cost.numpy(), ref, atol=1e-9)
    assert lie.so3_exp(torch.zeros(0, 3)).shape == (0, 3, 3)


def test_quaternion_matches_scipy():
    R = Rotation.random(200, random_state=3)
    q = lie.matrix_to_quaternion(torch.from_numpy(R.as_matrix())).numpy()
    ref = R.as_quat(scalar_first=True)
    ref *= np.sign(ref[:, :1])
    np.testing.assert_allclose(q, ref, atol=1e-12)
    np.testing.assert_allclose(lie.quaternion_to_matrix(torch.from_numpy(q)).numpy(), R.as_matrix(), atol=1e-12)


def test_geodesic_endpoints_and_midpoint():
    gen = torch.Generator().manual_seed(4)
    R0, R1 = (lie.random_so3(50, generator=gen, dtype=torch.float64) for _ in range(2))
    torch.testing.assert_close(lie.so3_geodesic(R0, R1, 0.0), R0)
    torch.testing.assert_close(lie.so3_geodesic(R0, R1, 1.0), R1)
    mid = lie.so3_geodesic(R0, R1, torch.full((50,), 0.5, dtype=torch.float64)).numpy()
    total = _geodesic(R0.numpy(), R1.numpy())
    np.testing.assert_allclose(_geodesic(R0.numpy(), mid), total / 2, atol=1e-9)
    np.testing.assert_allclose(_geodesic(mid, R1.numpy()), total / 2, atol=1e-9)


def test_haar_uniformity():
    """Angle CDF (theta - sin theta) / pi and uniform axis directions (KS tests)."""
    R = lie.random_so3(20000, generator=torch.Generator().manual_seed(5), dtype=torch.float64)
    angle = Rotation.from_matrix(R.numpy()).magnitude()
    assert stats.kstest(angle, lambda t: (t - np.sin(t)) / np.pi).pvalue > 1e-3
    for column in range(3):  # each column of a Haar rotation is uniform on S^2
        z = R[:, 2, column].numpy()
        assert stats.kstest(z, stats.uniform(-1, 2).cdf).pvalue > 1e-3
    # A biased sampler fails the same test: Gaussian rotation vectors are not Haar.
    biased = Rotation.from_rotvec(RNG.normal(size=(20000, 3))).magnitude()
    assert stats.kstest(biased, lambda t: (t - np.sin(t)) / np.pi).pvalue < 1e-3


def test_random_so3_is_reproducible():
    a = lie.random_so3(4, generator=torch.Generator().manual_seed(7))
    b = lie.random_so3(4, generator=torch.Generator().manual_seed(7))
    torch.testing.assert_close(a, b)
    assert a.dtype == torch.float32


def test_project_to_so3():
    R = torch.from_numpy(Rotation.random(100, random_state=6).as_matrix())
    torch.testing.assert_close(lie.project_to_so3(R), R)
    noisy = R + 0.05 * torch.randn(100, 3, 3, dtype=torch.float64)
    P = lie.project_to_so3(noisy)
    torch.testing.assert_close(P @ P.transpose(-1, -2), torch.eye(3, dtype=torch.float64).expand(100, 3, 3))
    assert torch.allclose(torch.linalg.det(P), torch.ones(100, dtype=torch.float64))
    reflection = torch.diag(torch.tensor([1.0, 1.0, -1.0], dtype=torch.float64))
    assert torch.linalg.det(lie.project_to_so3(reflection)) > 0
    # Nearest in Frobenius norm: no random rotation is closer than the projection.
    others = torch.from_numpy(Rotation.random(500, random_state=7).as_matrix())
    m = noisy[0]
    assert (P[0] - m).norm() <= (others - m).norm(dim=(-1, -2)).min()


def test_gram_schmidt_6d():
    R = torch.from_numpy(Rotation.random(20, random_state=8).as_matrix())
    x = torch.cat((R[..., 0], R[..., 1]), -1) * 3.0
    torch.testing.assert_close(lie.gram_schmidt_6d(x), R)
    G = lie.gram_schmidt_6d(torch.randn(20, 6, dtype=torch.float64))
    assert torch.allclose(torch.linalg.det(G), torch.ones(20, dtype=torch.float64))


def test_pose_matrix_roundtrip():
    R = lie.random_so3(6, dtype=torch.float64)
    p = torch.randn(6, 3, dtype=torch.float64)
    H = lie.pose_to_matrix(R, p)
    assert H.shape == (6, 4, 4)
    torch.testing.assert_close(H[:, 3], torch.tensor([0, 0, 0, 1.0], dtype=torch.float64).expand(6, 4))
    R2, p2 = lie.matrix_to_pose(H)
    torch.testing.assert_close(R2, R)
    torch.testing.assert_close(p2, p)


@pytest.mark.parametrize("angle", [0.0, 1e-7, 1e-4, 1.0, np.pi - 1e-4, np.pi - 1e-7])
def test_gradients_are_finite_at_the_hard_cases(angle):
    axis = torch.tensor(_axes(1)[0])
    v = (angle * axis).clone().requires_grad_(True)
    R = lie.so3_exp(v)
    (R.sum() + lie.so3_log(R).sum() + lie.so3_angle(R)).backward()
    assert torch.isfinite(v.grad).all()
    Rleaf = torch.from_numpy(Rotation.from_rotvec((angle * axis).numpy()).as_matrix()).requires_grad_(True)
    lie.so3_log(Rleaf).sum().backward()
    assert torch.isfinite(Rleaf.grad).all()


def test_exp_gradient_matches_finite_differences():
    v = torch.tensor([0.3, -0.2, 0.5], dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lie.so3_exp, (v,))
    R = lie.so3_exp(torch.tensor([0.1, 2.0, -0.4], dtype=torch.float64)).requires_grad_(True)
    assert torch.autograd.gradcheck(lie.so3_log, (R,))
