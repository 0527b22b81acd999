"""Every test docs/guarantees.md names as holding a promise exists: a renamed or removed test
cannot leave a promise standing on nothing."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGE = (ROOT / "docs" / "guarantees.md").read_text()


def test_every_named_test_exists() -> None:
    named = re.findall(r"`([\w/]+\.py)::(\w+)", PAGE)
    assert len(named) > 100  # the page's table, not an empty match
    missing = [f"{f}::{t}" for f, t in named
               if not (ROOT / "tests" / f).is_file() or not re.search(rf"^def {t}\(", (ROOT / "tests" / f).read_text(), re.M)]  # fmt: skip
    assert not missing, missing


def test_every_test_file_named_whole_exists() -> None:
    whole = re.findall(r"`([\w/]+\.py)` \(every test\)", PAGE)
    assert whole and all((ROOT / "tests" / f).is_file() for f in whole), whole
