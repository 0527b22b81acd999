"""What a learned sampler knows of the object besides its VN descriptor: shape moments and,
optionally, an object frame the trunk works in.

Two equivariant quantities of a re-centred cloud X (N points):

* the second-moment matrix M = X^T X / N (3 x 3), which rotates as R M R^T;
* the principal frame F (3 x 3, columns = axes, det +1): the eigenvectors of M, largest
  eigenvalue first, each signed so that the cloud's third moment along it is non-negative, the
  third axis completing a right-handed frame. It rotates as F -> R F wherever it is well defined
  (distinct eigenvalues, non-zero skew along the first two axes); where it is not, the object is
  symmetric in that respect to second/third order, and any consistent choice serves.

`object_context` turns a VN encoder's output into what the per-point trunk reads, in one of two
backbone modes (`frame` in the configs):

* "none", the paper's plain configuration: z = the C output vectors scaled to unit RMS (the raw
  output is tiny and nearly rank 1, docs/training.md) and M, both in the frame of the data; the trunk
  must learn SO(3) from augmentation.
* "principal": everything is expressed in the principal frame F: z = F^T V (invariant), the
  eigenvalues of M, and the grasp is mapped in by (R, p) -> (F^T R, F^T p) and its prediction out
  by (F R', F p'). The sampler is then SO(3)-equivariant by construction, and the trunk learns the
  object in one frame (up to the symmetric cases above).
"""

from __future__ import annotations

from typing import Literal

import torch
from torch import Tensor

__all__ = ["FrameMode", "FRAME_MODES", "second_moment", "principal_frame", "context_dim",
           "object_context", "pose_into_frame", "pose_out_of_frame"]  # fmt: skip

FrameMode = Literal["none", "principal"]
FRAME_MODES: tuple[str, ...] = ("none", "principal")
_EPS = 1e-24  # on a mean square: the raw VN output is ~1e-5, so a larger floor would swamp it


def second_moment(cloud: Tensor) -> Tensor:
    """M = X^T X / N of re-centred clouds: (B, N, 3) -> (B, 3, 3)."""
    return cloud.transpose(-1, -2) @ cloud / cloud.shape[-2]


def principal_frame(cloud: Tensor) -> Tensor:
    """Principal frame of re-centred clouds (see the module docstring).

    Computed in float64 without gradient (the frame is a function of the data, not a parameter).

    Args:
        cloud: (B, N, 3), centroid at the origin.
    Returns:
        (B, 3, 3) rotations (columns e1, e2, e3 = e1 x e2), in the cloud's dtype.
    """
    with torch.no_grad():
        x = cloud.double()
        _, vecs = torch.linalg.eigh(second_moment(x))  # ascending eigenvalues
        axes = vecs.flip(-1)[..., :2]  # (B, 3, 2): largest two
        skew = ((x @ axes) ** 3).mean(-2)  # (B, 2) third moment along each axis
        axes = axes * torch.where(skew < 0, -1.0, 1.0)[..., None, :].to(x)
        e3 = torch.linalg.cross(axes[..., 0], axes[..., 1], dim=-1)
        return torch.cat((axes, e3[..., None]), dim=-1).to(cloud.dtype)


def context_dim(out_channels: int, frame: FrameMode) -> int:
    """Length of `object_context` for a VN encoder with `out_channels` vectors."""
    return 3 * out_channels + (9 if frame == "none" else 3)


def object_context(vectors: Tensor, cloud: Tensor, frame: FrameMode) -> tuple[Tensor, Tensor | None]:
    """The trunk's object input and, in "principal" mode, the object frame.

    Args:
        vectors: (B, C, 3) VN encoder output for `cloud`.
        cloud: (B, N, 3) re-centred (normalised-frame) clouds.
        frame: "none" or "principal".
    Returns:
        context (B, context_dim) and F (B, 3, 3) (None in "none" mode). "none": unit-RMS vectors
        flattened, then M flattened; "principal": unit-RMS F^T v_c flattened, then M's
        eigenvalues in descending order.
    """
    if frame not in FRAME_MODES:
        raise ValueError(f"frame must be one of {FRAME_MODES}, got {frame!r}")
    rms = vectors.pow(2).mean((-1, -2), keepdim=True).add(_EPS).sqrt()
    unit = vectors / rms  # the raw output is ~1e-5 (RMS), before and after training; its direction is what counts
    moment = second_moment(cloud)
    if frame == "none":
        return torch.cat((unit.flatten(-2), moment.flatten(-2)), dim=-1), None
    F = principal_frame(cloud)
    local = unit @ F  # (B, C, 3): rows v_c^T F = (F^T v_c)^T
    eigenvalues = torch.einsum("bji,bjk,bki->bi", F, moment, F)  # diag(F^T M F)
    return torch.cat((local.flatten(-2), eigenvalues), dim=-1), F


def pose_into_frame(F: Tensor, R: Tensor, p: Tensor) -> tuple[Tensor, Tensor]:
    """A pose expressed in the object frame F: (R, p) -> (F^T R, F^T p).

    Args:
        F: (..., 3, 3) object frames, broadcastable with the poses.
        R: (..., 3, 3); p: (..., 3).
    """
    return F.transpose(-1, -2) @ R, (p[..., None, :] @ F)[..., 0, :]


def pose_out_of_frame(F: Tensor, R: Tensor, p: Tensor) -> tuple[Tensor, Tensor]:
    """Inverse of `pose_into_frame`: (R', p') -> (F R', F p')."""
    return F @ R, (F @ p[..., None])[..., 0]
