"""The normalised frame learned samplers work in, and the fixed-size clouds they read.

The frame is re-centred on the cloud centroid and scaled (SE3Dif and EquiGraspFlow use x8, which
makes an N(0, I) translation prior about 12.5 cm wide in metres).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from grasp_bench.bench.core.lie import pose_to_matrix, project_to_so3

__all__ = ["cloud_centroid", "to_frame", "from_frame", "normalise_batch", "resample_cloud", "ObjectCode", "encode_object",
           "network_cloud", "poses_in_metres"]  # fmt: skip


def cloud_centroid(cloud: Tensor) -> Tensor:
    """(..., N, 3) -> (..., 3) mean point."""
    return cloud.mean(dim=-2)


def to_frame(x: Tensor, centroid: Tensor, scale: float) -> Tensor:
    """Points or translations (..., M, 3) in metres -> normalised frame; centroid (..., 3)."""
    return (x - centroid[..., None, :]) * scale


def from_frame(x: Tensor, centroid: Tensor, scale: float) -> Tensor:
    """Inverse of `to_frame`: normalised (..., M, 3) -> metres."""
    return x / scale + centroid[..., None, :]


_BATCH_KEYS = ("cloud", "grasps", "sdf_points", "sdf_values")


def normalise_batch(batch: dict[str, Tensor], scale: float, like: Tensor | None = None) -> dict[str, Tensor]:
    """A training batch in metres -> the normalised frame (re-centred on each cloud's centroid).

    Args:
        batch: cloud (B, N, 3), grasps (B, G, 4, 4), and optionally sdf_points (B, S, 3) and
            sdf_values (B, S), all in metres in a common (augmented) object frame; other keys
            (the loader's object ids) are ignored.
        scale: the model's frame scale.
        like: a tensor (a network parameter) whose dtype and device the batch is cast to first;
            None keeps the batch's.
    Returns:
        cloud (B, N, 3), R1 (B, G, 3, 3), p1 (B, G, 3), sdf_points (B, S, 3), sdf_values (B, S)
        in normalised units (the SDF keys only when given), and centroid (B, 3).
    """
    batch = {k: batch[k] if like is None else batch[k].to(like) for k in _BATCH_KEYS if k in batch}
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


@dataclass(frozen=True)
class ObjectCode:
    """What a learned sampler's `encode` keeps per object, reused by every `sample` call.

    Attributes:
        object_id: the observation's name.
        z: (D_z,) the object code the network is conditioned on (normalised frame).
        frame: (3, 3) object frame, or None (no object frame).
        centroid: (3,) cloud centroid in the object frame (metres).
    """

    object_id: str
    z: Tensor
    frame: Tensor | None
    centroid: Tensor


def network_cloud(cloud: np.ndarray, num_points: int, scale: float, device: torch.device) -> tuple[Tensor, Tensor]:
    """An observed (N, 3) cloud in metres as a network reads it: exactly `num_points` points
    (`resample_cloud`), float32, re-centred and scaled, with a batch axis: (1, num_points, 3);
    and its centroid (3,) in metres."""
    cloud_t = torch.as_tensor(resample_cloud(cloud, num_points), dtype=torch.float32, device=device)
    centroid = cloud_t.mean(0)
    return to_frame(cloud_t, centroid, scale)[None], centroid


def encode_object(net: torch.nn.Module, object_id: str, cloud: np.ndarray, num_points: int, scale: float,
                  device: torch.device) -> tuple[ObjectCode, Tensor]:
    """The `encode` of a network whose `encode(cloud)` returns (z, F) on the shared backbone
    (graspmf, se3dif, bridger): the cloud as the network reads it (`network_cloud`), encoded
    once without gradients.

    Returns:
        the `ObjectCode` (z and F without their batch axis, F None without an object frame), and
        the network's cloud (1, num_points, 3), for what a method keeps besides.
    """
    network_input, centroid = network_cloud(cloud, num_points, scale, device)
    with torch.no_grad():
        z, F = net.encode(network_input)
    return ObjectCode(object_id, z[0], None if F is None else F[0], centroid), network_input


def poses_in_metres(R: Tensor, p: Tensor, centroid: Tensor, scale: float) -> np.ndarray:
    """Sampled poses (n, 3, 3), (n, 3) in the normalised frame -> (n, 4, 4) float64 homogeneous
    matrices in metres, rotations re-projected onto SO(3) in float64 (network heads are float32)."""
    p = from_frame(p, centroid, scale)
    return pose_to_matrix(project_to_so3(R.detach().double()), p.detach().double()).cpu().numpy()
