"""Training loop of GraspMF (Algorithm 1): Adam on `GraspMFLoss`, resumable and deterministic.

Every `save_every` steps the full training state (weights, optimizer, torch RNG, step) is
written atomically next to the checkpoint as `<name>.state.pt`; a rerun with the same settings
continues from it and ends with the same weights as an uninterrupted run. The batch order is a
function of (seed, epoch) only, so resuming skips the batches an epoch already consumed.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import torch

from grasp_bench.bench.atomic import atomic_path
from grasp_bench.bench.data.torch_dataset import GraspDataset, make_loader
from grasp_bench.bench.errors import GraspBenchError
from grasp_bench.methods.graspmf.checkpoint import save_checkpoint
from grasp_bench.methods.graspmf.config import GraspMFConfig
from grasp_bench.methods.graspmf.loss import GraspMFLoss
from grasp_bench.methods.graspmf.model import GraspMFNet

__all__ = ["TrainConfig", "train_graspmf", "state_path"]


@dataclass(frozen=True)
class TrainConfig:
    """Optimisation settings (the shipped configuration trains in under 30 min on 2 cores).

    Attributes:
        steps: Adam steps.
        objects_per_batch: objects per batch (the paper: 2).
        grasps_per_object: successful grasps per object per batch (the paper: 200).
        cloud_points: points per cloud.
        sdf_points: SDF samples per object.
        lr: Adam learning rate, constant (the paper: 1e-4).
        save_every: steps between saves of the resumable state.
        threads: torch intra-op threads.
    """

    steps: int = 3000
    objects_per_batch: int = 2
    grasps_per_object: int = 64
    cloud_points: int = 1024
    sdf_points: int = 512
    lr: float = 1e-4
    save_every: int = 100
    threads: int = 1


def state_path(checkpoint: Path) -> Path:
    """Where the resumable training state of `checkpoint` lives."""
    return checkpoint.with_suffix(".state.pt")


def _identity(config: GraspMFConfig, train: TrainConfig, seed: int, manifest_hash: str) -> dict[str, Any]:
    return {"config": config.to_dict(), "train": asdict(train), "seed": seed, "manifest": manifest_hash}


def train_graspmf(
    config: GraspMFConfig,
    out: Path,
    data: Path | None = None,
    train: TrainConfig = TrainConfig(),
    seed: int = 0,
    resume: bool = True,
    progress: bool = True,
) -> Path:
    """Train a GraspMF variant on the `train` split and write its checkpoint to `out`.

    Raises:
        GraspBenchError: the dataset has no trainable object.
    """
    torch.set_num_threads(train.threads)
    dataset = GraspDataset(data, "train", n_grasps=train.grasps_per_object, n_points=train.cloud_points,
                           n_sdf=train.sdf_points, rotate=True, seed=seed)  # fmt: skip
    if len(dataset) == 0:
        raise GraspBenchError("the train split has no object with a successful grasp")
    identity = _identity(config, train, seed, dataset.manifest_hash)
    torch.manual_seed(seed)
    net = GraspMFNet(config.model)
    optimizer = torch.optim.Adam(net.parameters(), lr=train.lr)
    loss_fn = GraspMFLoss(config)
    step = 0
    state_file = state_path(Path(out))
    state_file.parent.mkdir(parents=True, exist_ok=True)
    if resume and state_file.is_file():
        state = torch.load(state_file, weights_only=False)
        if state["identity"] != identity:
            # The lambda_semi ramp depends on the total steps, so even a longer run of the same
            # model is a different run: never resume it silently, never overwrite it silently.
            raise GraspBenchError(
                f"{state_file} holds a run with other settings (model, training config, seed or "
                "dataset); train with --fresh to start over, or choose another --out"
            )
        net.load_state_dict(state["weights"])
        optimizer.load_state_dict(state["optimizer"])
        torch.set_rng_state(state["rng"])
        step = state["step"]

    def save_state() -> None:
        with atomic_path(state_file) as tmp:
            torch.save({"identity": identity, "weights": net.state_dict(), "optimizer": optimizer.state_dict(),
                        "rng": torch.get_rng_state(), "step": step}, tmp)  # fmt: skip

    batches_per_epoch = -(-len(dataset) // train.objects_per_batch)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=train.steps, initial=step, unit="step", desc=f"train {config.variant}")
    net.train()
    while step < train.steps:
        epoch, skip = divmod(step, batches_per_epoch)
        dataset.set_epoch(epoch)
        for i, batch in enumerate(make_loader(dataset, batch_size=train.objects_per_batch)):
            if i < skip:
                continue
            loss = loss_fn(net, batch, step, train.steps)
            optimizer.zero_grad(set_to_none=True)
            loss.total.backward()
            optimizer.step()
            step += 1
            if bar is not None:
                bar.update(1)
                bar.set_postfix({k: f"{v:.3f}" for k, v in loss.log().items()}, refresh=False)
            if step % train.save_every == 0 or step == train.steps:
                save_state()
            if step >= train.steps:
                break
    if bar is not None:
        bar.close()
    net.eval()
    save_checkpoint(out, net, config, dataset.manifest_hash, step)
    return Path(out)
