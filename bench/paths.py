"""Where the shipped artifacts live (overridable by environment variables)."""

from __future__ import annotations

import os
from pathlib import Path

PACKAGE_ROOT = Path(__file__).resolve().parent.parent


def checkpoint_dir() -> Path:
    """Directory of method checkpoints: `$GRASP_BENCH_CHECKPOINTS` or the shipped `checkpoints/`."""
    override = os.environ.get("GRASP_BENCH_CHECKPOINTS")
    return Path(override) if override else PACKAGE_ROOT / "checkpoints"
