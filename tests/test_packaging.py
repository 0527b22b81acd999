"""Packaging: every sub-package in the tree is installed, nothing generic lands top-level, and a
built wheel ships every checkpoint."""

import fnmatch
import re
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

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


# What a wheel must ship of checkpoints/: every checkpoint and its validation curve, in every
# sub-folder (partial/, acronym/), and nothing that training leaves beside one.
_SHIPPED_SUFFIXES = (".pt", ".validation.csv", ".validation.png")
_LEFTOVERS = (".state.pt", ".lock")
# Paths the docs write as `checkpoints/...`; NAME and METHOD stand for any method.
_DOC_PATH = re.compile(r"checkpoints/[A-Za-z0-9_.*/-]+")
# A report records the commands of its runs as they were typed, folders of that time included.
_RECORDED = ("docs/results/report/",)
_COPY_IGNORED = shutil.ignore_patterns(".git", ".venv", ".tox", "runs", "build", "dist", "*.egg-info",
                                       "__pycache__", ".pytest_cache", ".ruff_cache", "tests", "docs")


def _shipped_checkpoint_files(root: Path) -> set[str]:
    """Checkpoint files under `root/checkpoints`, relative to `root` (leftovers of training left out)."""
    return {p.relative_to(root).as_posix() for p in (root / "checkpoints").rglob("*")
            if p.is_file() and p.name.endswith(_SHIPPED_SUFFIXES) and not p.name.endswith(_LEFTOVERS)}


@pytest.fixture(scope="module")
def wheel_files(tmp_path_factory: pytest.TempPathFactory) -> set[str]:
    """The files of a wheel built from a copy of the tree (paths inside `grasp_bench/`), with a
    training state planted beside a checkpoint to show that such leftovers stay out.

    The copy keeps setuptools' build folders out of the working tree; about 2 s.
    """
    tmp = tmp_path_factory.mktemp("wheel")
    src, out = tmp / "src", tmp / "out"
    shutil.copytree(ROOT, src, ignore=_COPY_IGNORED)
    (src / "checkpoints" / "partial" / "leftover.state.pt").write_bytes(b"state")
    build = "import sys; from setuptools import build_meta; build_meta.build_wheel(sys.argv[1])"
    done = subprocess.run([sys.executable, "-c", build, str(out)], cwd=src, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    (wheel,) = out.glob("*.whl")
    with zipfile.ZipFile(wheel) as z:
        return {name.removeprefix("grasp_bench/") for name in z.namelist() if name.startswith("grasp_bench/")}


def test_the_wheel_ships_every_checkpoint_in_every_folder(wheel_files):
    shipped = _shipped_checkpoint_files(ROOT)
    assert {f.split("/")[1] for f in shipped if f.count("/") > 1} >= {"partial", "acronym"}
    in_wheel = {f for f in wheel_files if f.startswith("checkpoints/")}
    assert in_wheel == shipped, f"missing: {sorted(shipped - in_wheel)}; extra: {sorted(in_wheel - shipped)}"


def _doc_checkpoint_paths() -> dict[str, str]:
    """Each checkpoint path the tracked docs name -> the first page naming it."""
    listed = subprocess.run(["git", "ls-files", "-z", "*.md"], cwd=ROOT, capture_output=True, check=True)
    found: dict[str, str] = {}
    for rel in sorted(filter(None, listed.stdout.decode().split("\0"))):
        if rel.startswith(("tests/", *_RECORDED)):
            continue
        for path in _DOC_PATH.findall((ROOT / rel).read_text()):
            found.setdefault(path.rstrip("./"), rel)
    return found


def test_every_checkpoint_path_the_docs_name_is_in_the_wheel(wheel_files):
    named = _doc_checkpoint_paths()
    assert "checkpoints/acronym/graspmf.pt" in named and "checkpoints/partial/NAME.pt" in named
    unmatched = []
    for path, page in named.items():
        pattern = path.replace("NAME", "*").replace("METHOD", "*")
        if not any(fnmatch.fnmatch(f, pattern) or f.startswith(f"{pattern}/") for f in wheel_files):
            unmatched.append(f"{page}: {path}")
    assert not unmatched, f"named by the docs, not in the wheel: {unmatched}"


def test_the_wheel_ships_the_large_sets_labels(wheel_files):
    """`data restore` (and `train` on a fresh install) reads the labels pack from the package."""
    assert "bench/data/large_labels.h5" in wheel_files
