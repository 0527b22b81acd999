"""Where the shipped artifacts live (overridable by environment variables)."""

from __future__ import annotations

import os
from pathlib import Path

PACKAGE_ROOT = Path(__file__).resolve().parents[2]


def checkpoint_dir() -> Path:
    """Directory of method checkpoints: `$GRASP_BENCH_CHECKPOINTS` or the shipped `checkpoints/`."""
    override = os.environ.get("GRASP_BENCH_CHECKPOINTS")
    return Path(override) if override else PACKAGE_ROOT / "checkpoints"


def default_train_out(checkpoint_file: str, observation: str = "full") -> Path:
    """Where `grasp-bench train` writes when `--out` is not given: `runs/train/FILE`, or
    `runs/train/partial/FILE` for single views, relative to the working folder.

    Never the shipped `checkpoints/` folder, so a bare `train` cannot overwrite a shipped
    checkpoint; replacing one takes an explicit `--out`.
    """
    root = Path("runs") / "train"
    return (root / "partial" if observation == "partial" else root) / checkpoint_file
