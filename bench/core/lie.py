"""Batched Lie-group maths on SO(3) x R^3 in torch (float32 or float64, any leading batch shape).

A grasp is a pair (R, p): R of shape (..., 3, 3) and p of shape (..., 3), or a homogeneous
(..., 4, 4) matrix. Every function is differentiable, with finite gradients at the hard cases
(rotation angles at 0 and at pi), and follows the usual conventions: `so3_exp(v)` is the
rotation by |v| about v / |v|, `so3_log` returns the rotation vector with angle in [0, pi].
"""

from __future__ import annotations

import torch
from torch import Tensor

__all__ = [
    "hat",
    "vee",
    "so3_exp",
    "so3_log",
    "so3_angle",
    "so3_geodesic",
    "matrix_to_quaternion",
    "quaternion_to_matrix",
    "random_so3",
    "project_to_so3",
    "gram_schmidt_6d",
    "pose_distance",
    "pose_to_matrix",
    "matrix_to_pose",
]

# Below this angle (rad) the series expansions replace the closed forms, whose ratios are 0/0.
_SMALL_ANGLE = 1e-3


def hat(v: Tensor) -> Tensor:
    """Skew-symmetric matrix of a vector: hat(v) @ w == cross(v, w).

    Args:
        v: (..., 3).
    Returns:
        (..., 3, 3).
    """
    x, y, z = v.unbind(-1)
    zero = torch.zeros_like(x)
    rows = (
        torch.stack((zero, -z, y), dim=-1),
        torch.stack((z, zero, -x), dim=-1),
        torch.stack((-y, x, zero), dim=-1),
    )
    return torch.stack(rows, dim=-2)


def vee(W: Tensor) -> Tensor:
    """Inverse of `hat`, reading the antisymmetric part of W.

    Args:
        W: (..., 3, 3), assumed (close to) skew-symmetric.
    Returns:
        (..., 3).
    """
    return 0.5 * torch.stack(
        (W[..., 2, 1] - W[..., 1, 2], W[..., 0, 2] - W[..., 2, 0], W[..., 1, 0] - W[..., 0, 1]),
        dim=-1,
    )


def so3_exp(v: Tensor) -> Tensor:
    """Exponential map so(3) -> SO(3) (Rodrigues), stable and differentiable at v = 0.

    Args:
        v: (..., 3) rotation vectors.
    Returns:
        (..., 3, 3) rotation matrices.
    """
    theta2 = (v * v).sum(-1)
    small = theta2 < _SMALL_ANGLE**2
    # Evaluate sqrt/sin only on a safe argument so that neither branch produces NaN gradients.
    theta = torch.sqrt(torch.where(small, torch.ones_like(theta2), theta2))
    a = torch.where(small, 1.0 - theta2 / 6.0 + theta2**2 / 120.0, torch.sin(theta) / theta)
    b = torch.where(
        small, 0.5 - theta2 / 24.0 + theta2**2 / 720.0, (1.0 - torch.cos(theta)) / theta**2
    )
    K = hat(v)
    eye = torch.eye(3, dtype=v.dtype, device=v.device).expand(K.shape)
    return eye + a[..., None, None] * K + b[..., None, None] * (K @ K)


def matrix_to_quaternion(R: Tensor) -> Tensor:
    """Unit quaternion (w, x, y, z) with w >= 0 of a rotation matrix (Shepperd's method).

    The branch is chosen per matrix by the largest of (trace, R00, R11, R22), so the division is
    always by a quantity >= 1/2: accurate at every angle, pi included.

    Args:
        R: (..., 3, 3).
    Returns:
        (..., 4).
    """
    m00, m11, m22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    trace = m00 + m11 + m22
    # 4 * q_i^2 for each branch's leading component; the largest is >= 1.
    lead = torch.stack((1 + trace, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22), -1)
    s21, s02, s10 = R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]
    a10, a02, a21 = R[..., 1, 0] + R[..., 0, 1], R[..., 0, 2] + R[..., 2, 0], R[..., 2, 1] + R[..., 1, 2]
    # Row k holds 4 * q_k * q for branch k.
    candidates = torch.stack(
        (
            torch.stack((lead[..., 0], s21, s02, s10), -1),
            torch.stack((s21, lead[..., 1], a10, a02), -1),
            torch.stack((s02, a10, lead[..., 2], a21), -1),
            torch.stack((s10, a02, a21, lead[..., 3]), -1),
        ),
        dim=-2,
    )
    best = lead.argmax(-1)
    scale = 2.0 * torch.sqrt(lead.clamp_min(0.25))  # = 4 |q_k| on the chosen branch
    chosen = torch.gather(candidates, -2, best[..., None, None].expand(*best.shape, 1, 4))[..., 0, :]
    q = chosen / torch.gather(scale, -1, best[..., None])
    q = q / q.norm(dim=-1, keepdim=True)
    sign = torch.where(q[..., :1] < 0, -torch.ones_like(q[..., :1]), torch.ones_like(q[..., :1]))
    return q * sign


def quaternion_to_matrix(q: Tensor) -> Tensor:
    """Rotation matrix of a (not necessarily unit) quaternion (w, x, y, z).

    Args:
        q: (..., 4).
    Returns:
        (..., 3, 3).
    """
    q = q / q.norm(dim=-1, keepdim=True)
    w, x, y, z = q.unbind(-1)
    rows = (
        torch.stack((1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)), -1),
        torch.stack((2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)), -1),
        torch.stack((2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)), -1),
    )
    return torch.stack(rows, dim=-2)


def so3_log(R: Tensor) -> Tensor:
    """Logarithm map SO(3) -> so(3) as a rotation vector with angle in [0, pi].

    Goes through the quaternion (the robust route near pi, where R - R^T vanishes): with
    q = (cos(a/2), sin(a/2) n), log R = 2 atan2(|q_xyz|, w) / |q_xyz| * q_xyz. At exactly pi the
    sign of the axis is arbitrary (both vectors are logarithms).

    Args:
        R: (..., 3, 3) rotation matrices.
    Returns:
        (..., 3).
    """
    q = matrix_to_quaternion(R)
    w, xyz = q[..., 0], q[..., 1:]
    n2 = (xyz * xyz).sum(-1)
    small = n2 < (_SMALL_ANGLE / 2) ** 2
    n = torch.sqrt(torch.where(small, torch.ones_like(n2), n2))
    # Small angles: atan(n / w) / n = (1 - x^2/3 + x^4/5) / w with x^2 = n^2 / w^2 (w ~ 1 there).
    w_safe = torch.where(small, w, torch.ones_like(w))
    x2 = n2 / w_safe**2
    factor = torch.where(small, (1 - x2 / 3 + x2**2 / 5) / w_safe, torch.atan2(n, w) / n)
    return 2.0 * factor[..., None] * xyz


def so3_angle(R: Tensor) -> Tensor:
    """Rotation angle in [0, pi], i.e. |log R|, computed stably at every angle.

    Args:
        R: (..., 3, 3).
    Returns:
        (...,).
    """
    return so3_log(R).norm(dim=-1)


def so3_geodesic(R0: Tensor, R1: Tensor, t: Tensor | float) -> Tensor:
    """Point at time t on the geodesic from R0 (t = 0) to R1 (t = 1): R0 exp(t log(R0^T R1)).

    Args:
        R0, R1: (..., 3, 3), broadcastable.
        t: scalar or (...,) broadcastable with the batch shape.
    Returns:
        (..., 3, 3).
    """
    t = torch.as_tensor(t, dtype=R0.dtype, device=R0.device)
    delta = so3_log(R0.transpose(-1, -2) @ R1)
    return R0 @ so3_exp(t[..., None] * delta)


def random_so3(
    n: int,
    *,
    generator: torch.Generator | None = None,
    dtype: torch.dtype = torch.float32,
    device: torch.device | str | None = None,
) -> Tensor:
    """Haar-uniform random rotations, from normalised Gaussian quaternions.

    Args:
        n: number of rotations.
        generator: torch generator for reproducible draws.
    Returns:
        (n, 3, 3).
    """
    q = torch.randn(n, 4, generator=generator, dtype=torch.float64, device=device)
    return quaternion_to_matrix(q).to(dtype)


def project_to_so3(M: Tensor) -> Tensor:
    """Nearest rotation in Frobenius norm (orthogonal Procrustes by SVD, det fixed to +1).

    Args:
        M: (..., 3, 3) arbitrary matrices.
    Returns:
        (..., 3, 3) rotations U diag(1, 1, det(U V^T)) V^T.
    """
    U, _, Vh = torch.linalg.svd(M)
    det = torch.linalg.det(U @ Vh)
    ones = torch.ones_like(det)
    D = torch.diag_embed(torch.stack((ones, ones, det), dim=-1))
    return U @ D @ Vh


def gram_schmidt_6d(x: Tensor) -> Tensor:
    """Rotation from the 6-D representation of Zhou et al. 2019 (two columns, Gram-Schmidt).

    Args:
        x: (..., 6), the first and second column before orthonormalisation.
    Returns:
        (..., 3, 3) with columns b1, b2, b1 x b2.
    """
    a1, a2 = x[..., :3], x[..., 3:]
    b1 = torch.nn.functional.normalize(a1, dim=-1)
    b2 = torch.nn.functional.normalize(a2 - (b1 * a2).sum(-1, keepdim=True) * b1, dim=-1)
    b3 = torch.linalg.cross(b1, b2, dim=-1)
    return torch.stack((b1, b2, b3), dim=-1)


def pose_distance(R_a: Tensor, p_a: Tensor, R_b: Tensor, p_b: Tensor, lam: float = 0.1) -> Tensor:
    """Grasp distance d = |log(R_a^T R_b)| + lam |p_a - p_b| (the benchmark's EMD cost).

    Arguments broadcast, so (n, 1, 3, 3) against (1, m, 3, 3) gives an (n, m) cost matrix.

    Args:
        R_a, R_b: (..., 3, 3).
        p_a, p_b: (..., 3).
        lam: weight of the translation term (metres -> radians).
    Returns:
        (...,).
    """
    return so3_angle(R_a.transpose(-1, -2) @ R_b) + lam * (p_a - p_b).norm(dim=-1)


def pose_to_matrix(R: Tensor, p: Tensor) -> Tensor:
    """Homogeneous matrix from rotation and translation.

    Args:
        R: (..., 3, 3).
        p: (..., 3).
    Returns:
        (..., 4, 4).
    """
    top = torch.cat((R, p[..., :, None]), dim=-1)
    bottom = torch.zeros(*top.shape[:-2], 1, 4, dtype=R.dtype, device=R.device)
    bottom[..., 0, 3] = 1
    return torch.cat((top, bottom), dim=-2)


def matrix_to_pose(H: Tensor) -> tuple[Tensor, Tensor]:
    """Rotation and translation of homogeneous matrices.

    Args:
        H: (..., 4, 4).
    Returns:
        R (..., 3, 3) and p (..., 3).
    """
    return H[..., :3, :3], H[..., :3, 3]
