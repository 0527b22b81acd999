"""BRIDGER's source distributions over 6-D grasp coordinates x = [p, log R] (object frame).

* "heuristic" (the public grasp code): R ~ Haar and p = -(r_max + margin) R e_z, with r_max the
  largest distance of a (re-centred, normalised) cloud point from the centroid: the gripper sits on
  a sphere around the object, its approach axis (+z) pointing at the centre.
* "gaussian": x ~ N(0, I_6).

Drawn in the object frame, both are rotation invariant in distribution, and the same seed gives
the same coordinates whatever the orientation of the cloud.
"""

from __future__ import annotations

import torch
from torch import Tensor

from grasp_bench.methods.api import random_so3, so3_log

__all__ = ["cloud_radius", "sample_source"]


def cloud_radius(cloud: Tensor) -> Tensor:
    """r_max of re-centred clouds: (B, N, 3) -> (B,)."""
    return cloud.norm(dim=-1).amax(-1)


def sample_source(kind: str, radius: Tensor, n: int, margin: float = 0.5,
                  generator: torch.Generator | None = None) -> Tensor:  # fmt: skip
    """n source samples per radius.

    Args:
        kind: "heuristic" or "gaussian".
        radius: (B,) r_max per object.
        n: samples per object.
        margin: distance beyond r_max (heuristic source).
        generator: for seeded draws (sampling); None uses torch's global RNG (training).
    Returns:
        (B, n, 6) coordinates [p, log R], in radius's dtype and device.
    """
    B = radius.shape[0]
    if kind == "gaussian":
        x = torch.randn(B * n, 6, generator=generator, dtype=torch.float64)
        return x.view(B, n, 6).to(radius)
    if kind != "heuristic":
        raise ValueError(f"unknown source {kind!r}")
    R = random_so3(B * n, generator=generator, dtype=torch.float64).view(B, n, 3, 3).to(radius)
    p = -(radius[:, None, None] + margin) * R[..., 2]  # R e_z, the approach axis
    return torch.cat((p, so3_log(R)), dim=-1)
