"""A training run's resumable state (`<checkpoint>.state.pt`): where it lives, what it holds,
and when it belongs to the run about to start.

The state holds the run's identity (method, config, trainer settings, seed, training-set
manifest, kernels, shard count), the weights, Adam's moments, torch's RNG, the step and the
training seconds. A state resumes only the run its identity names; its history of kernel
changes (`--resume-across-kernels`) travels with it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.methods.common.checkpoint import load_torch_file

__all__ = ["KERNEL_CHANGES", "STATE_KEYS", "state_path", "current_identity", "load_state"]


def state_path(checkpoint: Path) -> Path:
    """Where the resumable training state of `checkpoint` lives."""
    return Path(checkpoint).with_suffix(".state.pt")


KERNEL_CHANGES = "kernel_changes"
"""A run identity's history of kernel changes, [step, from, to] each (`--resume-across-kernels`)."""
STATE_KEYS = frozenset({"identity", "weights", "optimizer", "rng", "step", "train_seconds"})


def current_identity(identity: Any) -> Any:
    """A stored run identity in today's spelling: states saved before `observation` replaced
    the flag `partial_views` (True: single views) resume as the same run."""
    train = identity.get("train") if isinstance(identity, dict) else None
    if not isinstance(train, dict) or "partial_views" not in train:
        return identity
    train = {k: v for k, v in train.items() if k != "partial_views"}
    if identity["train"]["partial_views"] is True:
        train["observation"] = "partial"
    return {**identity, "train": train}


def _without(mapping: dict[str, Any], key: str) -> dict[str, Any]:
    return {k: v for k, v in mapping.items() if k != key}


def load_state(path: Path, identity: dict[str, Any], across_kernels: bool = False) -> dict[str, Any]:
    """The state at `path` if it belongs to the run `identity` names. The run's history of kernel
    changes (`kernel_changes`: [step, from, to] each) is taken over into `identity`; with
    `across_kernels`, a state whose kernels alone differ resumes, that change appended."""
    state = load_torch_file(path, "training state")
    if not isinstance(state, dict) or set(state) != STATE_KEYS:
        raise GraspBenchError(f"{path} is not a grasp-bench training state; train with --fresh to "
                              "start over, or choose another --out")  # fmt: skip
    stored = dict(current_identity(state["identity"]))
    changes = stored.pop(KERNEL_CHANGES, [])
    identity.pop(KERNEL_CHANGES, None)
    kernels_alone_differ = stored != identity and _without(stored, "kernels") == _without(identity, "kernels")
    if across_kernels and kernels_alone_differ:
        changes = [*changes, [int(state["step"]), stored.get("kernels"), identity["kernels"]]]
        stored["kernels"] = identity["kernels"]
    if changes:
        identity[KERNEL_CHANGES] = changes
    settings = _without(identity, KERNEL_CHANGES)
    if stored != settings:
        # A schedule may depend on the total steps, so even a longer run of the same model is a
        # different run: never resume it silently, never overwrite it silently.
        differ = sorted(k for k in {*stored, *settings} if stored.get(k) != settings.get(k))
        hint = ""
        if differ == ["kernels"] and not across_kernels:
            hint = (f" (made under kernels {stored.get('kernels', 'unrecorded')}, this process runs "
                    f"{identity['kernels']}: resume where those kernels run, e.g. with --kernels pinned "
                    "if it was made so, or go on under these with --resume-across-kernels)")
        if differ == ["data_parallel"]:
            n = stored.get("data_parallel", 1)
            hint = (f" (trained in {n} shards, this run in {identity.get('data_parallel', 1)}: resume it with "
                    f"--data-parallel {n}, torchrun --nproc-per-node {n} or --shards {n})")
        raise GraspBenchError(
            f"{path} holds a run with other settings ({', '.join(differ)} differ){hint}; "
            "train with --fresh to start over, or choose another --out"
        )
    return state
