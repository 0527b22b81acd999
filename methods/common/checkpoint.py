"""The one checkpoint format of every learned method, and the safe loader of torch files.

A checkpoint is `torch.save` of a dict:

    format          "grasp-bench-checkpoint/2" (format 1, without `training`, is read too)
    method          the registered method name the weights belong to
    config          the method's config as a plain nested dict (`SerialisableConfig.to_dict`)
    weights         the network's state_dict (CPU tensors)
    manifest_hash   sha256 of the training dataset's manifest (None if not trained on one)
    step            optimisation steps taken
    train_seconds   wall-clock training time (None if unknown)
    training        what the trainer ran: the method config, its settings (`TrainConfig.identity`),
                    seed, training-set manifest, kernels, shard count and processes (None if not
                    recorded);
                    what `bench.runner.series` reads to tell one recipe from another

Every torch file (checkpoints and `<checkpoint>.state.pt` training states) is read with
`weights_only=True`, so a file holding other objects is refused, never unpickled, and every
failure is one `TorchFileError` line. Files are written atomically, with the same bytes for the
same content (torch names the archive after the file, so the bytes are made in memory first).
"""

from __future__ import annotations

import io
import os
import pickle
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torch import Tensor, nn

from grasp_bench.bench.core.atomic import atomic_path
from grasp_bench.bench.core.errors import TorchFileError

__all__ = [
    "CHECKPOINT_FORMAT",
    "Checkpoint",
    "save_torch_file",
    "load_torch_file",
    "save_checkpoint",
    "read_checkpoint",
    "weights_mismatch",
]

CHECKPOINT_FORMAT = "grasp-bench-checkpoint/2"
_KEYS_V1 = frozenset({"format", "method", "config", "weights", "manifest_hash", "step", "train_seconds"})
_KEYS = _KEYS_V1 | {"training"}


@dataclass(frozen=True)
class Checkpoint:
    """A checkpoint's contents (`config` still a plain dict: the method parses it)."""

    method: str
    config: dict[str, Any]
    weights: dict[str, Tensor]
    manifest_hash: str | None
    step: int
    train_seconds: float | None
    training: dict[str, Any] | None = None


def save_torch_file(path: Path | str, data: Any) -> Path:
    """`torch.save(data)` to `path`, atomically (a killed save leaves the old file or none)."""
    buffer = io.BytesIO()
    torch.save(data, buffer)  # in memory: the archive is named "archive", not after a temp file
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(buffer.getbuffer())
            f.flush()
            os.fsync(f.fileno())
    return Path(path)


def load_torch_file(path: Path | str, what: str = "checkpoint", device: str = "cpu") -> Any:
    """Read a torch file with `weights_only=True`.

    Raises:
        TorchFileError: the file is missing, unreadable, corrupt or truncated, or holds objects
            other than tensors and plain containers (a pickle payload is refused, not run).
    """
    path = Path(path)
    if not path.is_file():
        raise TorchFileError(f"{what} {path} does not exist")
    try:
        with warnings.catch_warnings():  # e.g. torch's multi-line note on a foreign pickle protocol
            warnings.simplefilter("ignore")
            return torch.load(path, map_location=device, weights_only=True)
    except Exception as exc:  # noqa: BLE001 - zip, EOF, OS, pickle and torch errors: one line each
        if isinstance(exc, pickle.UnpicklingError) and "Unsupported global" in str(exc):
            # Not torch's multi-line advice (`weights_only=False`): that is what must not be done.
            reason = "it holds objects other than tensors and plain data; refused without running it"
        else:
            reason = f"corrupt, truncated or not a torch file ({_first_sentence(exc)})"
        raise TorchFileError(f"{what} {path} cannot be read: {reason}") from None


def _first_sentence(exc: Exception) -> str:
    lines = str(exc).strip().splitlines()
    text = lines[0] if lines and isinstance(exc, (RuntimeError, OSError)) else ""
    text = text.split(". ")[0].rstrip(".")[:100]
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def save_checkpoint(
    path: Path | str,
    *,
    method: str,
    config: Any,
    net: nn.Module,
    manifest_hash: str | None,
    step: int,
    train_seconds: float | None = None,
    training: dict[str, Any] | None = None,
) -> Path:
    """Write the checkpoint format above for `net`; `config` has `to_dict()` or is a dict;
    `training` is the trainer's record of the run (plain data)."""
    weights = {k: v.detach().cpu() for k, v in net.state_dict().items()}
    config_dict = config if isinstance(config, dict) else config.to_dict()
    return save_torch_file(path, {
        "format": CHECKPOINT_FORMAT, "method": method, "config": config_dict, "weights": weights,
        "manifest_hash": manifest_hash, "step": int(step),
        "train_seconds": None if train_seconds is None else float(train_seconds), "training": training,
    })  # fmt: skip


def _format_version(value: object) -> int | None:
    """N of a `grasp-bench-checkpoint/N` format string, None for anything else."""
    prefix = CHECKPOINT_FORMAT.rsplit("/", 1)[0] + "/"
    if isinstance(value, str) and value.startswith(prefix) and value[len(prefix):].isdigit():
        return int(value[len(prefix):])
    return None


def _check_format(data: Any, path: Path | str) -> None:
    """Refuse a torch file that is not a checkpoint of this format, saying which it is.

    Raises:
        TorchFileError: a checkpoint of a newer format (upgrade grasp-bench), or another file.
    """
    found = data.get("format") if isinstance(data, dict) else None
    version = _format_version(found)
    if version is not None and version > _format_version(CHECKPOINT_FORMAT):  # type: ignore[operator]
        raise TorchFileError(f"checkpoint {path} has format {found!r}, newer than the {CHECKPOINT_FORMAT!r} "
                             "this grasp-bench reads; upgrade grasp-bench, or retrain it with "
                             "`grasp-bench train METHOD`")  # fmt: skip
    if (found, set(data)) in ((CHECKPOINT_FORMAT, _KEYS), ("grasp-bench-checkpoint/1", _KEYS_V1)):
        return
    what = f"format {found!r}, keys {sorted(data)}" if isinstance(data, dict) else f"a {type(data).__name__}"
    raise TorchFileError(f"{path} is not a grasp-bench checkpoint (expected format {CHECKPOINT_FORMAT!r} "
                         f"with keys {sorted(_KEYS)}, found {what}); retrain it with `grasp-bench train METHOD`")


def weights_mismatch(expected: dict[str, Tensor], found: dict[str, Tensor]) -> str | None:
    """What keeps `found` (a checkpoint's weights) from loading into a network whose state dict
    is `expected`, in a few words, or None when every name and shape agrees.

    Names the first missing, unexpected or differently shaped tensor and how many differ, so a
    checkpoint of another architecture (other sizes in its config) is refused by name.
    """
    missing = [k for k in expected if k not in found]
    unexpected = [k for k in found if k not in expected]
    shapes = [k for k in expected if k in found and tuple(found[k].shape) != tuple(expected[k].shape)]
    if shapes:
        k = shapes[0]
        return (f"tensor {k!r} has shape {tuple(found[k].shape)} in the file, {tuple(expected[k].shape)} in "
                f"the network; {len(shapes)} of {len(expected)} tensors differ in shape")
    if missing or unexpected:
        first = f"lacks {missing[0]!r}" if missing else f"has an unexpected {unexpected[0]!r}"
        return f"the file {first} ({len(missing)} tensors missing, {len(unexpected)} unexpected)"
    return None


def read_checkpoint(path: Path | str, device: str = "cpu") -> Checkpoint:
    """Load and check a checkpoint file (any method's).

    Raises:
        TorchFileError: unreadable (see `load_torch_file`) or not in the checkpoint format.
    """
    data = load_torch_file(path, "checkpoint", device)
    _check_format(data, path)
    weights = data["weights"]
    if not isinstance(weights, dict) or not all(isinstance(v, Tensor) for v in weights.values()):
        raise TorchFileError(f"checkpoint {path}: `weights` is not a state dict of tensors")
    if not isinstance(data["config"], dict) or not isinstance(data["method"], str):
        raise TorchFileError(f"checkpoint {path}: `config` must be a dict and `method` a name")
    return Checkpoint(data["method"], data["config"], weights, data["manifest_hash"], int(data["step"]),
                      data["train_seconds"], data.get("training"))  # fmt: skip
