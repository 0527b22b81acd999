"""Shared helpers of the method tests."""

from __future__ import annotations

import torch

from grasp_bench.bench.core.lie import random_so3


def toy_batch(B: int = 2, G: int = 5, S: int = 20) -> dict[str, torch.Tensor]:
    """A loader-like batch in metres: B small random clouds with G grasps and S SDF samples each."""
    g = torch.Generator().manual_seed(3)
    cloud = 0.05 * torch.randn(B, 48, 3, generator=g) + torch.tensor([0.3, -0.1, 0.2])
    R = random_so3(B * G, generator=g).reshape(B, G, 3, 3)
    p = 0.1 * torch.randn(B, G, 3, generator=g) + torch.tensor([0.3, -0.1, 0.2])
    grasps = torch.eye(4).repeat(B, G, 1, 1)
    grasps[..., :3, :3], grasps[..., :3, 3] = R, p
    sdf_points = 0.1 * torch.randn(B, S, 3, generator=g) + torch.tensor([0.3, -0.1, 0.2])
    sdf_values = torch.rand(B, S) * 0.05
    batch = {"cloud": cloud, "grasps": grasps, "sdf_points": sdf_points, "sdf_values": sdf_values}
    return {**batch, "object_id": ["a", "b"], "centroid": torch.zeros(B, 3)}  # loader extras


def asymmetric_cloud(n: int = 300, seed: int = 0):
    """An (n, 3) float32 cloud in metres with distinct principal axes and skews (so that its
    principal frame is well defined), away from the origin."""
    import numpy as np

    x = np.random.default_rng(seed).exponential(1.0, size=(n, 3)) * np.array([0.03, 0.015, 0.006])
    return (x + np.array([0.1, -0.05, 0.2])).astype(np.float32)


def rotation_deviation(sampler, T: int, n: int = 16, seed: int = 5, rotations: int = 3) -> float:
    """Largest |Q P - P_Q| entry over a few rotations Q, where P are the poses a sampler draws for a
    cloud and P_Q those it draws, with the same seed, for the cloud rotated by Q about the origin."""
    import numpy as np
    from scipy.spatial.transform import Rotation

    from grasp_bench.bench.core.interface import ObjectObservation

    cloud = asymmetric_cloud()
    with sampler.grad_mode():
        base = sampler.sample(sampler.encode(ObjectObservation("c", cloud)), n=n, T=T, seed=seed).poses
        worst = 0.0
        for Q in Rotation.random(rotations, random_state=2).as_matrix():
            obs = ObjectObservation("c", (cloud.astype(np.float64) @ Q.T).astype(np.float32))
            poses = sampler.sample(sampler.encode(obs), n=n, T=T, seed=seed).poses
            H = np.eye(4)
            H[:3, :3] = Q
            worst = max(worst, float(np.abs(H @ base - poses).max()))
    return worst
