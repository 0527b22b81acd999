"""Where a trained endpoint network's error comes from: one jump X(H_t, t, 1) by its start time t.

GraspMF's network predicts the endpoint Ĥ1 = X_θ(H, s, t); sampling at T steps chains T of its
chords from the prior, and T = 1 is the single jump X(H_0, 0, 1). This probe starts the jump on
the training interpolant instead: for positives H1 of an object and prior draws H0, the pose
H_t = Exp_{H0}(t Log_{H0}(H1)) is where the sampler would stand at time t if it had followed the
data, and X(H_t, t, 1) is the network's answer from there: the flow map's endpoint, which only the
semigroup term trains. Beside it, X(H_t, t, t), the endpoint the flow-matching anchor trains (the
instantaneous velocity's, a posterior mean of the grasps given H_t). Their errors against the
nearest positive (`bench.runner.metrics.nearest_positive_errors`), beside those of H_t itself, separate
two limits:

- near the data (t -> 1) the jump must land at least as close as its start: if it does not, the
  network cannot hold a pose still and its precision bounds every budget;
- from far (t -> 0) the jump must find the grasps from the cloud alone: what one- and few-step
  sampling relies on, while many short chords need the map only near its diagonal s = t.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from grasp_bench.methods.api import (
    ObjectObservation,
    interpolate,
    nearest_positive_errors,
    poses_in_metres,
    sample_prior,
    to_frame,
)
from grasp_bench.methods.graspmf.sampler import GraspMFSampler

__all__ = ["JumpErrors", "jump_errors"]


@dataclass(frozen=True)
class JumpErrors:
    """Nearest-positive errors at one start time t, means over the probed positives.

    Attributes:
        t: start time on the interpolant.
        start_rot_deg, start_centre_cm, start_within: of H_t itself (where the jump starts).
        jump_rot_deg, jump_centre_cm, jump_within: of X(H_t, t, 1) (where it lands).
        anchor_rot_deg, anchor_centre_cm, anchor_within: of X(H_t, t, t) (the anchor's endpoint).
    """

    t: float
    start_rot_deg: float
    start_centre_cm: float
    start_within: float
    jump_rot_deg: float
    jump_centre_cm: float
    jump_within: float
    anchor_rot_deg: float
    anchor_centre_cm: float
    anchor_within: float


def jump_errors(
    sampler: GraspMFSampler,
    observation: ObjectObservation,
    positives: np.ndarray,
    times: Sequence[float],
    n: int = 100,
    seed: int = 0,
) -> list[JumpErrors]:
    """One jump from the interpolant at each start time, for one object.

    Args:
        sampler: a trained GraspMF sampler (any variant).
        observation: the object's cloud in metres, in the frame of `positives`.
        positives: (m, 4, 4) successful grasps (metres, object frame).
        times: start times in [0, 1].
        n: positives probed (drawn without replacement; all of them when there are fewer).
        seed: draws the probed positives and the prior poses.
    Returns:
        One `JumpErrors` per time, in the order given.
    """
    if len(positives) == 0:
        raise ValueError(f"{observation.object_id}: no successful grasp to probe")
    if any(not 0.0 <= t <= 1.0 for t in times):
        raise ValueError(f"start times must lie in [0, 1], got {list(times)}")
    rng = np.random.default_rng(seed)
    probed = positives[rng.choice(len(positives), min(n, len(positives)), replace=False)]
    code = sampler.encode(observation)
    scale = sampler.config.model.scale
    H1 = torch.as_tensor(probed, dtype=torch.float32, device=code.centroid.device)
    R1, p1 = H1[:, :3, :3], to_frame(H1[None, :, :3, 3], code.centroid, scale)[0]
    std = sampler.config.loss.prior_translation_std
    R0, p0 = sample_prior(len(H1), generator=torch.Generator().manual_seed(seed), translation_std=std)
    R0, p0 = R0.to(R1), p0.to(p1)
    rows = []
    for t in times:
        tt = torch.full((len(H1),), float(t), dtype=p1.dtype, device=p1.device)
        Rt, pt = interpolate(R0, p0, R1, p1, tt)
        with torch.no_grad():
            jump = sampler.net(code.z, code.frame, Rt, pt, tt, torch.ones_like(tt))
            anchor = sampler.net(code.z, code.frame, Rt, pt, tt, tt)
        errors = [nearest_positive_errors(poses_in_metres(R, p, code.centroid, scale), positives)
                  for R, p in ((Rt, pt), jump, anchor)]  # fmt: skip
        rows.append(JumpErrors(float(t), *(e[k] for e in errors for k in ("rot_deg", "centre_cm", "within"))))
    return rows
