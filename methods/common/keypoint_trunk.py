"""The per-point trunk input every keypoint network reads: [object code, embedding, point].

GraspMF's endpoint network and the score/energy networks of the diffusion baselines all run one
MLP over points (gripper keypoints at a pose, or SDF query points), each point seeing the
object's code, its own embedding (plus time features) and its coordinates, DeepSDF-style.
"""

from __future__ import annotations

import torch
from torch import Tensor

__all__ = ["trunk_input"]


def trunk_input(z: Tensor, embedding: Tensor, points: Tensor) -> Tensor:
    """Concatenates [z, embedding, x] per point.

    Args:
        z: (..., D_z) object codes, broadcastable with the batch shape `...` of the points.
        embedding: (..., M, D) per-point embedding (point and time features already summed).
        points: (..., M, 3) the points themselves.
    Returns:
        (..., M, D_z + D + 3).
    """
    batch = points.shape[:-2]
    z = z.expand(*batch, z.shape[-1])[..., None, :].expand(*points.shape[:-1], -1)
    return torch.cat((z, embedding, points), dim=-1)
