"""The normalised frame learned samplers work in, and the fixed-size clouds they read.

The frame is re-centred on the cloud centroid and scaled (SE3Dif and EquiGraspFlow use x8, which
makes an N(0, I) translation prior about 12.5 cm wide in metres).
"""

from __future__ import annotations

import numpy as np
from torch import Tensor

__all__ = ["cloud_centroid", "to_frame", "from_frame", "normalise_batch", "resample_cloud"]


def cloud_centroid(cloud: Tensor) -> Tensor:
    """(..., N, 3) -> (..., 3) mean point."""
    return cloud.mean(dim=-2)


def to_frame(x: Tensor, centroid: Tensor, scale: float) -> Tensor:
    """Points or translations (..., M, 3) in metres -> normalised frame; centroid (..., 3)."""
    return (x - centroid[..., None, :]) * scale


def from_frame(x: Tensor, centroid: Tensor, scale: float) -> Tensor:
    """Inverse of `to_frame`: normalised (..., M, 3) -> metres."""
    return x / scale + centroid[..., None, :]


def normalise_batch(batch: dict[str, Tensor], scale: float) -> dict[str, Tensor]:
    """A training batch in metres -> the normalised frame (re-centred on each cloud's centroid).

    Args:
        batch: cloud (B, N, 3), grasps (B, G, 4, 4), and optionally sdf_points (B, S, 3) and
            sdf_values (B, S), all in metres in a common (augmented) object frame.
        scale: the model's frame scale.
    Returns:
        cloud (B, N, 3), R1 (B, G, 3, 3), p1 (B, G, 3), sdf_points (B, S, 3), sdf_values (B, S)
        in normalised units (the SDF keys only when given), and centroid (B, 3).
    """
    cloud = batch["cloud"]
    centroid = cloud_centroid(cloud)
    grasps = batch["grasps"].to(cloud.dtype)
    out = {
        "cloud": to_frame(cloud, centroid, scale),
        "R1": grasps[..., :3, :3],
        "p1": to_frame(grasps[..., :3, 3], centroid, scale),
        "centroid": centroid,
    }
    if "sdf_points" in batch:
        out["sdf_points"] = to_frame(batch["sdf_points"].to(cloud.dtype), centroid, scale)
        out["sdf_values"] = batch["sdf_values"].to(cloud.dtype) * scale
    return out


def resample_cloud(cloud: np.ndarray, num_points: int) -> np.ndarray:
    """Exactly `num_points` points of an (N, 3) cloud, deterministically.

    A fixed-seed subset without replacement when N >= num_points, else all points plus a
    fixed-seed draw with replacement.
    """
    rng = np.random.default_rng(0)
    n = len(cloud)
    if n >= num_points:
        idx = np.sort(rng.choice(n, num_points, replace=False))
    else:
        idx = np.concatenate((np.arange(n), rng.choice(n, num_points - n, replace=True)))
    return cloud[idx]
