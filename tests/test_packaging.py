"""Packaging: every sub-package in the tree is installed, and nothing generic lands top-level."""

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_every_package_folder_is_listed_in_pyproject():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert config["package-dir"] == {"grasp_bench": "."}
    listed = set(config["packages"])
    skip = {"tests", ".venv", ".tox", "build"}
    found = {"grasp_bench"}
    for init in ROOT.rglob("__init__.py"):
        rel = init.parent.relative_to(ROOT)
        if rel.parts and (rel.parts[0] in skip or rel.parts[0].startswith(".")):
            continue
        if rel.parts:
            found.add(".".join(("grasp_bench", *rel.parts)))
    assert found == listed, f"missing from pyproject: {found - listed}; stale: {listed - found}"
