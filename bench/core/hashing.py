"""The one canonical-JSON hasher (job keys, manifest hashes, the simulator fingerprint) and the
one file hasher (checkpoints, object files, the labels pack).

Equal content gives equal text (sorted keys, no whitespace, ASCII), so equal content gives
equal digests on every machine. Standard library only, in `bench/core/`: every room imports it,
`sim/` included.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

__all__ = ["canonical_json", "sha256_json", "file_sha256"]


def canonical_json(data: Any) -> str:
    """JSON with sorted keys and no whitespace; values JSON cannot encode are written as str()."""
    return json.dumps(data, sort_keys=True, separators=(",", ":"), ensure_ascii=True, default=str)


def sha256_json(data: Any) -> str:
    """sha256 hex digest of `canonical_json(data)`."""
    return hashlib.sha256(canonical_json(data).encode()).hexdigest()


def file_sha256(path: str | Path) -> str:
    """sha256 hex digest of a file's bytes, read in 1 MiB blocks (keys results to the exact data
    they came from)."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()
