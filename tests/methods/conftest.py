"""Shared helpers of the method tests."""

from __future__ import annotations

import torch

from grasp_bench.bench.lie import random_so3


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
