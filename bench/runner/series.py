"""A training run's kept checkpoints as rows of one sweep: success rate against training compute.

`grasp-bench train NAME --keep-steps S1,S2,… --out DIR/NAME.pt` keeps the run's weights at those
steps as `DIR/steps/STEP/NAME.pt`. `grasp-bench sweep --series DIR` plans every method kept there
as one row per step, named `NAME@STEP` (`series_row`), so the checkpoints of one run never
supersede each other in the store (a row's jobs are keyed with its own checkpoint) and never mix
with the rows of the shipped checkpoints. Each row's `method_info` in the run record carries its
`series_record`: the base method, the step, the training recipe's digest and the compute spent,
which is all `reports.compute_curve` needs to draw success rate against steps and core-hours.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.core.hashing import sha256_json
from grasp_bench.bench.core.interface import GraspSampler

__all__ = ["SERIES_SEP", "series_row", "kept_step_folders", "series_record", "recipe_digest"]

SERIES_SEP = "@"
"""Joins a method and a step in a series row's name: `graspmf@2500`."""

# What a run records that is not its recipe: the kernels it ran under (and where they changed),
# its processes, threads and how often it saved its state (the same recipe trained on another CPU
# is the same point of the same curve).
_NOT_RECIPE = ("kernels", "kernel_changes", "processes")
_NOT_RECIPE_TRAIN = ("threads", "save_every")


def series_row(method: str, step: int) -> str:
    """The row name of `method`'s checkpoint kept at `step`."""
    return f"{method}{SERIES_SEP}{int(step)}"


def kept_step_folders(run_dir: Path) -> list[tuple[int, Path]]:
    """The folders `run_dir/steps/STEP` that `train --keep-steps` wrote, by increasing step.

    Raises:
        GraspBenchError: `run_dir` has no such folder.
    """
    run_dir = Path(run_dir)
    root = run_dir / "steps"
    found = sorted((int(p.name), p) for p in root.iterdir() if p.is_dir() and p.name.isdigit()) if root.is_dir() else []
    if not found:
        raise GraspBenchError(f"--series {run_dir}: no kept checkpoints there (steps/STEP/NAME.pt, written by "
                              "`grasp-bench train NAME --keep-steps S1,S2,... --out DIR/NAME.pt`)")
    return found


def recipe_digest(training: dict[str, Any] | None) -> str | None:
    """A short digest of what defines a training run's curve: the method and its config, the
    trainer's settings (steps, learning-rate schedule, batch, …), the seed, the training set and
    the shard count; not the kernels, threads or processes it ran on. None for a checkpoint that does not
    record its training (format 1)."""
    if training is None:
        return None
    kept = {k: v for k, v in training.items() if k not in _NOT_RECIPE}
    if isinstance(kept.get("train"), dict):
        kept["train"] = {k: v for k, v in kept["train"].items() if k not in _NOT_RECIPE_TRAIN}
    return sha256_json(kept)[:16]


def series_record(cls: type[GraspSampler], method: str, step: int, checkpoint: Path) -> dict[str, Any]:
    """What a series row records of its checkpoint (plain data, into the run's `method_info`).

    Keys: `series_of` (the method), `step`, `recipe` (`recipe_digest`), `total_steps` (the
    run's `--steps`, None if unrecorded), `train_seconds` (wall time to this step, validation
    included) and `core_seconds`: that time the trainer's CPU threads and processes held, as
    the checkpoint records them (those of the run's last stretch, if a resume changed them;
    None when it records no training; on a GPU, still CPU threads times wall time).

    Raises:
        GraspBenchError: the method's checkpoints record no step, or this one says it was taken
            at another step than its folder's.
    """
    record = cls.checkpoint_record(checkpoint)
    if record is None:
        raise GraspBenchError(f"--series: {method}'s checkpoints do not record their training step")
    if record["step"] != step:
        raise GraspBenchError(f"{checkpoint}: a checkpoint of step {record['step']} in the folder of step {step}")
    training = record.get("training")
    settings = (training or {}).get("train", {})
    seconds = record.get("train_seconds")
    cores = None if training is None else int(settings.get("threads", 1)) * int(training.get("processes", 1))
    return {"series_of": method, "step": step, "recipe": recipe_digest(training),
            "total_steps": settings.get("steps"), "train_seconds": seconds,
            "core_seconds": None if seconds is None or cores is None else seconds * cores}
