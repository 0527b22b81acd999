"""What a learned sampler knows of the object besides its VN descriptor: shape moments and,
optionally, an object frame the trunk works in.

Two equivariant quantities of a re-centred cloud X (N points):

* the second-moment matrix M = X^T X / N (3 x 3), which rotates as R M R^T;
* the principal frame F (3 x 3, columns = axes, det +1): the eigenvectors of M, largest
  eigenvalue first, each signed so that the cloud's third moment along it is non-negative, the
  third axis completing a right-handed frame. It rotates as F -> R F wherever it is well defined
  (distinct eigenvalues, non-zero skew along the first two axes).

  A fresh surface sample of the same object gives the same frame, up to the object's real
  symmetries and to what `frame_ambiguity` flags from the cloud's own sampling error (N points):
  an axis *sign* whose third moment is within `AMBIGUOUS_SE` standard errors of zero (a phone, a
  book: resampling may flip it), and a *pair of axes* whose eigenvalue gap lets them turn by more
  than 10 degrees about the third axis at that many standard errors (a mug's or a cap's near-round
  cross-section). That ambiguity is trained over by the data, not ignored: every training item
  is a fresh surface sample (`bench.data.torch_dataset`), so the network meets each object in the
  frames resampling gives, as often as resampling gives them, which are the frames a test sample
  of it gives (`tests/methods/test_frame_stability.py` checks both over every embedded object).
  Drawing the ambiguous parts of the frame uniformly at random instead was tried and dropped:
  it asks the network to learn a flagged mug in every turn about its axis, and a 300-step
  one-object fit then stayed at the prior's rotation error (31 against 35 degrees; 7 degrees
  with the frames resampling gives).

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

import math
from typing import Literal, NamedTuple

import torch
from torch import Tensor


__all__ = ["FrameMode", "FRAME_MODES", "AMBIGUOUS_SE", "FrameAmbiguity", "second_moment",
           "principal_frame", "frame_ambiguity", "context_dim",
           "object_context", "pose_into_frame", "pose_out_of_frame"]  # fmt: skip

FrameMode = Literal["none", "principal"]
FRAME_MODES: tuple[str, ...] = ("none", "principal")
_EPS = 1e-24  # on a mean square: the raw VN output is ~1e-5, so a larger floor would swamp it
AMBIGUOUS_SE = 4.0
"""Standard errors within which a third moment (of zero) or an eigenvalue gap leaves the frame
ambiguous: a fresh sample moves a statistic this far with a probability of about 1e-4."""
_PAIR_TOLERANCE = math.radians(10.0)  # an axis pair is ambiguous if it may turn by more


def second_moment(cloud: Tensor) -> Tensor:
    """M = X^T X / N of re-centred clouds: (B, N, 3) -> (B, 3, 3)."""
    return cloud.transpose(-1, -2) @ cloud / cloud.shape[-2]


class FrameAmbiguity(NamedTuple):
    """What of the principal frame a fresh sample of the same object may change, per cloud.

    Attributes:
        signs: (B, 2) bool, the sign of e1, e2 (third moment within `AMBIGUOUS_SE` errors of 0).
        pairs: (B, 2) bool, whether (e1, e2) and (e2, e3) may turn about the third axis by
            more than 10 degrees (eigenvalue gap within the off-diagonal moment's error).
    """

    signs: Tensor
    pairs: Tensor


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
        _, axes = _principal_axes(x)
        cubes = (x @ axes[..., :2]) ** 3  # (B, N, 2)
        e12 = axes[..., :2] * torch.where(cubes.mean(-2) < 0, -1.0, 1.0).to(x)[..., None, :]
        e3 = torch.linalg.cross(e12[..., 0], e12[..., 1], dim=-1)
        return torch.cat((e12, e3[..., None]), dim=-1).to(cloud.dtype)


def frame_ambiguity(cloud: Tensor) -> FrameAmbiguity:
    """What of the principal frame of re-centred clouds (B, N, 3) is ambiguous (module docstring)."""
    with torch.no_grad():
        x = cloud.double()
        return _ambiguity(x, *_principal_axes(x))


def _principal_axes(x: Tensor) -> tuple[Tensor, Tensor]:
    """Eigenvalues (B, 3), descending, and eigenvectors (B, 3, 3, columns) of M."""
    eigenvalues, vecs = torch.linalg.eigh(second_moment(x))  # ascending
    return eigenvalues.flip(-1), vecs.flip(-1)


def _ambiguity(x: Tensor, eigenvalues: Tensor, axes: Tensor) -> FrameAmbiguity:
    n = x.shape[-2] ** 0.5
    y = x @ axes  # (B, N, 3) coordinates along the axes
    cubes = y[..., :2] ** 3
    signs = cubes.mean(-2).abs() < AMBIGUOUS_SE * cubes.std(-2) / n
    # Resampling perturbs M's off-diagonal entry (i, j) in the eigenbasis by about its standard
    # error e_ij = std(y_i y_j) / sqrt(N), which turns axes i and j about the third by about
    # e_ij / (lambda_i - lambda_j) radians (first-order perturbation of eigenvectors).
    error = torch.stack([(y[..., i] * y[..., i + 1]).std(-1) / n for i in (0, 1)], -1)  # (B, 2)
    gaps = eigenvalues[..., :2] - eigenvalues[..., 1:]
    pairs = gaps * _PAIR_TOLERANCE < AMBIGUOUS_SE * error
    return FrameAmbiguity(signs, pairs)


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
