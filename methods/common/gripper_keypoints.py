"""Fixed gripper keypoints that move rigidly with a grasp pose, and their embedding.

The keypoints are SE3Dif's 30 points (robotgradient/grasp_diffusion, `get_3d_points.py`: the first
30 rows of a uniform sample of [-1, 1]^3 mapped by p * [0.7, 0.5, 0.7] + [0, 0, 0.5]), tabulated in
SE3Dif's x8 "scaled units" and stored here divided by 8, i.e. in metres in the ACRONYM Franka-hand
frame (origin at the hand base, +z approach, fingers along +-x): a box of about 15 x 11 x 16 cm
spanning z in [-2, 14] cm, which covers the palm and the finger volume (fingertips near z = 10 cm).
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

__all__ = [
    "SE3DIF_KEYPOINTS_SCALED",
    "SE3DIF_KEYPOINTS",
    "transform_keypoints",
    "KeypointEmbedding",
]

SE3DIF_KEYPOINTS_SCALED: tuple[tuple[float, float, float], ...] = (
    (0.560804, -0.438453, 0.539153),
    (-0.108830, -0.009429, 0.557307),
    (-0.563561, -0.384630, -0.146308),
    (-0.064731, 0.417666, 0.862267),
    (0.489732, 0.044594, 0.012750),
    (0.443959, 0.308264, 0.758081),
    (0.424744, -0.124433, 0.322715),
    (-0.504645, 0.182201, 0.130181),
    (-0.480807, -0.131462, 0.742985),
    (0.085320, -0.022319, 0.948173),
    (-0.255420, 0.135264, -0.073424),
    (-0.128034, -0.435878, 0.835289),
    (0.627456, -0.222385, 0.693279),
    (-0.504380, 0.118107, 1.061276),
    (0.327390, 0.407478, 0.490248),
    (0.468059, -0.318309, 0.310075),
    (0.632262, -0.024043, -0.114780),
    (-0.243857, 0.493200, 0.702951),
    (-0.178932, 0.396758, -0.107114),
    (0.071527, 0.346245, -0.020040),
    (0.139772, -0.388389, 1.144949),
    (0.478717, -0.364458, 0.798893),
    (0.399203, -0.310808, 0.744130),
    (0.184400, -0.392113, 0.143445),
    (0.613664, 0.003246, 0.947677),
    (-0.223026, -0.079875, -0.162327),
    (-0.075150, 0.409430, 1.081893),
    (-0.425100, -0.254809, -0.061722),
    (-0.070302, -0.157671, 0.169396),
    (-0.292920, 0.046133, 0.406806),
)
"""SE3Dif's 30 keypoints in its x8 scaled units (the control points of SE3Dif's public code, `robotgradient/grasp_diffusion`)."""

SE3DIF_KEYPOINTS: Tensor = torch.tensor(SE3DIF_KEYPOINTS_SCALED, dtype=torch.float64) / 8.0
"""(30, 3) the same keypoints in metres, hand frame."""


def transform_keypoints(R: Tensor, p: Tensor, keypoints: Tensor) -> Tensor:
    """Keypoints of a gripper at pose (R, p): x = R k + p.

    Args:
        R: (..., 3, 3).
        p: (..., 3).
        keypoints: (K, 3) in the hand frame.
    Returns:
        (..., K, 3).
    """
    return keypoints.to(R) @ R.transpose(-1, -2) + p[..., None, :]


class KeypointEmbedding(nn.Module):
    """Per-point embedding Linear(3, D) + SiLU of the gripper keypoints at a pose.

    Args:
        dim: D.
        keypoints: (K, 3) hand-frame keypoints in the units the poses use (a buffer, not trained).
    """

    def __init__(self, dim: int, keypoints: Tensor) -> None:
        super().__init__()
        self.register_buffer("keypoints", keypoints.to(torch.float32).clone())
        self.embed = nn.Sequential(nn.Linear(3, dim), nn.SiLU())

    @property
    def num_keypoints(self) -> int:
        return self.keypoints.shape[0]

    def points(self, R: Tensor, p: Tensor) -> Tensor:
        """(..., 3, 3), (..., 3) -> (..., K, 3) transformed keypoints."""
        return transform_keypoints(R, p, self.keypoints)

    def forward(self, R: Tensor, p: Tensor) -> Tensor:
        """(..., 3, 3), (..., 3) -> (..., K, D)."""
        return self.embed(self.points(R, p))
