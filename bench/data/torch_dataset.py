"""Training access: one item per object, re-centred and randomly rotated.

Item `i` of epoch `e` is a function of (seed, e, i) only, whatever the worker layout:
its generator is seeded with `[seed, e, i]`. With R = one `random_so3` draw and c the centroid
of the cloud (object frame), every quantity is mapped by x -> R (x - c):

* cloud (N, 3): a fresh area-uniform sample of the object's mesh, drawn for this item (or, with
  `observation="partial"`, a fresh single view: the points of a fresh `PARTIAL_SURFACE_POINTS`-point
  surface sample that a camera in a random direction sees, `bench.data.views.visible_points`).
  Never one stored point set again and again: a network shown the same points at every step
  learns those points, not the shape, and grasps the object only through them.
* grasps (G, 4, 4): G successful grasps drawn with replacement (partial: among those observed
  in that view, falling back to all positives when the view observes none),
* sdf_points (S, 3), sdf_values (S,) (distances are rotation invariant),
* centroid (3,): c, in the object frame, so that a grasp maps back as T_obj = [R^T | c] T.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset

from grasp_bench.bench.data.acronym import DataFileError, GraspFile
from grasp_bench.bench.data.manifest import load_manifest
from grasp_bench.bench.data.views import observed_grasps, surface_cloud, visible_points
from grasp_bench.bench.core.lie import random_so3
from grasp_bench.bench.core.observation import OBSERVATIONS

__all__ = ["GraspDataset", "make_loader", "PARTIAL_SURFACE_POINTS"]

PARTIAL_SURFACE_POINTS = 4096  # surface sample a fresh single view is cut from


class GraspDataset(Dataset):
    """Objects of one split that have at least one successful grasp.

    Args:
        data_dir: dataset folder (default: the embedded dataset).
        split: train / id / ood / real.
        n_grasps: G, successful grasps per item.
        n_points: N, cloud points per item (sampled without replacement when possible).
        n_sdf: S, SDF samples per item.
        rotate: apply a random SO(3) rotation (else R = I).
        observation: "full" (a fresh surface sample) or "partial" (a fresh single view), as
            `--observation` names it.
        seed: base seed.
    Raises:
        DataFileError: a file lacks the `sdf/` arrays (e.g. raw ACRONYM files).
    """

    def __init__(
        self,
        data_dir: str | Path | None = None,
        split: str = "train",
        n_grasps: int = 32,
        n_points: int = 1024,
        n_sdf: int = 1024,
        rotate: bool = True,
        observation: str = "full",
        seed: int = 0,
    ) -> None:
        if observation not in OBSERVATIONS:
            raise DataFileError(f"observation must be one of {', '.join(OBSERVATIONS)}, got {observation!r}")
        manifest = load_manifest(data_dir)
        self.manifest_hash = manifest.hash
        files: list[GraspFile] = [g for g in manifest.open(split) if g.success.any()]
        for g in files:
            for key in ("sdf/points", "sdf/values"):
                if key not in g.extras:
                    raise DataFileError(f"{g.path}: missing key '{key}' (needed for training)")
        self.files = files
        self.meshes = [g.mesh() for g in files]  # in metres: every item's cloud is drawn afresh
        self.n_grasps, self.n_points, self.n_sdf = n_grasps, n_points, n_sdf
        self.rotate, self.observation, self.seed = rotate, observation, seed
        self.epoch = 0

    def set_epoch(self, epoch: int) -> None:
        """Draw different rotations / samples in each epoch (call before iterating)."""
        self.epoch = epoch

    def __len__(self) -> int:
        return len(self.files)

    def __getitem__(self, i: int) -> dict[str, object]:
        g, mesh = self.files[i], self.meshes[i]
        rng = np.random.default_rng([self.seed, self.epoch, i])
        pos = g.success
        if self.observation == "partial":
            surface = surface_cloud(mesh, PARTIAL_SURFACE_POINTS, rng)
            direction = rng.normal(size=3)
            view = surface[visible_points(surface, direction / np.linalg.norm(direction))]
            seen = pos.copy()  # only the successful grasps need the (costly) observed test
            seen[pos] = observed_grasps(g.transforms[pos], view)
            pos = seen if seen.any() else pos
            cloud = view[rng.choice(len(view), self.n_points, replace=len(view) < self.n_points)]
        else:
            cloud = surface_cloud(mesh, self.n_points, rng)
        grasps = g.transforms[rng.choice(np.flatnonzero(pos), self.n_grasps, replace=True)]
        sdf_i = rng.choice(len(g.extras["sdf/values"]), self.n_sdf,
                           replace=len(g.extras["sdf/values"]) < self.n_sdf)  # fmt: skip
        c = cloud.astype(np.float64).mean(axis=0)
        if self.rotate:
            gen = torch.Generator().manual_seed(int(rng.integers(2**62)))
            R = random_so3(1, generator=gen, dtype=torch.float64)[0].numpy()
        else:
            R = np.eye(3)
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, -R @ c
        f32 = torch.float32
        return {
            "cloud": torch.as_tensor((cloud - c) @ R.T, dtype=f32),
            "grasps": torch.as_tensor(T @ grasps, dtype=f32),
            "sdf_points": torch.as_tensor((g.extras["sdf/points"][sdf_i] - c) @ R.T, dtype=f32),
            "sdf_values": torch.as_tensor(g.extras["sdf/values"][sdf_i], dtype=f32),
            "centroid": torch.as_tensor(c, dtype=f32),
            "rotation": torch.as_tensor(R, dtype=f32),
            "object_id": g.object_id,
        }


def make_loader(dataset: GraspDataset, batch_size: int = 8, shuffle: bool = True,
                num_workers: int = 0) -> DataLoader:  # fmt: skip
    """A DataLoader with batch dims first (object_id becomes a list); the shuffle order is
    seeded from the dataset's seed and epoch, so call `dataset.set_epoch(e)` first."""
    gen = torch.Generator().manual_seed(dataset.seed * 1_000_003 + dataset.epoch)
    return DataLoader(dataset, batch_size=batch_size, shuffle=shuffle, generator=gen,
                      num_workers=num_workers)  # fmt: skip
