"""GraspMF checkpoint files: torch.save of {weights, config, manifest_hash, step}."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from grasp_bench.bench.atomic import atomic_path
from grasp_bench.bench.errors import GraspBenchError
from grasp_bench.methods.graspmf.config import GraspMFConfig
from grasp_bench.methods.graspmf.model import GraspMFNet

__all__ = ["save_checkpoint", "load_checkpoint"]

_KEYS = ("weights", "config", "manifest_hash", "step")


def save_checkpoint(
    path: Path | str,
    net: GraspMFNet,
    config: GraspMFConfig,
    manifest_hash: str | None,
    step: int,
) -> None:
    """Writes the weights with the full config, the training manifest hash and the step."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().cpu() for k, v in net.state_dict().items()}
    data = {"weights": state, "config": config.to_dict(), "manifest_hash": manifest_hash}
    with atomic_path(path) as tmp:  # a killed save never leaves a truncated checkpoint
        torch.save({**data, "step": step}, tmp)


def load_checkpoint(path: Path | str, device: str = "cpu") -> tuple[GraspMFNet, dict[str, Any]]:
    """Rebuilds the network of a checkpoint.

    Returns:
        The network (eval mode, on `device`) and the checkpoint dict with `config` parsed into a
        GraspMFConfig.

    Raises:
        GraspBenchError: if the file is missing or is not a GraspMF checkpoint.
    """
    path = Path(path)
    if not path.is_file():
        raise GraspBenchError(f"checkpoint {path} does not exist")
    data = torch.load(path, map_location=device, weights_only=True)
    if not isinstance(data, dict) or any(k not in data for k in _KEYS):
        raise GraspBenchError(f"{path} is not a GraspMF checkpoint (expected keys {_KEYS})")
    config = GraspMFConfig.from_dict(data["config"])
    net = GraspMFNet(config.model)
    net.load_state_dict(data["weights"])
    return net.to(device).eval(), {**data, "config": config}
