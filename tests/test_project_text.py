"""The project speaks only of itself: no tracked text file refers to how it was made (its work
periods, tracker numbers, private notes) or to paths that exist on one machine only (a folder
beside the checkout, a scratch folder under the system's temporary directory). Sources are
cited by public name: a paper, a repository, a file.

The words looked for are assembled from pieces below, so that this file does not itself hold
the phrases it forbids."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# The forbidden words, in pieces (see the module docstring).
_PERIOD = "ses" + "sion"
_TICKET = "iss" + "ue"
_FILER = "fil" + "er"
_NOTES = "methods " + "no" + "tes"
_BESIDE = ".." + "/" + "shared"
_SCRATCH = "/" + "tmp"

# Each pattern is precise enough not to flag ordinary words ("issues" alone, "shared").
FORBIDDEN = {
    "a work period": re.compile(rf"\b{_PERIOD}s?\b", re.IGNORECASE),
    "a tracker number": re.compile(rf"\b{_TICKET}s?\s*#?\d+", re.IGNORECASE),
    "the one who filed": re.compile(rf"\bthe {_FILER}\b", re.IGNORECASE),
    "private notes": re.compile(rf"\b{_NOTES}\b", re.IGNORECASE),
    "a folder beside the checkout": re.compile(rf"{re.escape(_BESIDE)}\b|(?<![\w.-])shared/data/"),
    "a scratch path": re.compile(rf"(?<![\w.]){_SCRATCH}(?=/)"),
}
# Legitimate uses of that word: pytest's fixture scope and its test run of that name.
ALLOWED = re.compile(rf"""scope\s*=\s*["']{_PERIOD}["']|\b(test|pytest) {_PERIOD}\b""", re.IGNORECASE)
SKIP_SUFFIXES = {".obj", ".h5", ".pt", ".png", ".stl"}  # data, not prose


def findings(path: Path, text: str) -> list[str]:
    """'path:line: what (the match)' for every forbidden pattern in `text`."""
    out = []
    for number, line in enumerate(text.splitlines(), 1):
        line = ALLOWED.sub("", line)
        for what, pattern in FORBIDDEN.items():
            match = pattern.search(line)
            if match:
                out.append(f"{path}:{number}: {what} ({match.group(0)!r})")
    return out


def tracked_text_files() -> list[Path]:
    try:
        listed = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True,
                                check=True).stdout.decode().split("\0")
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout: the tracked files are unknown")
    this = Path(__file__).resolve().relative_to(ROOT)
    return [Path(p) for p in listed
            if p and Path(p).suffix not in SKIP_SUFFIXES and Path(p) != this]


def test_tracked_text_speaks_only_of_the_project():
    found = []
    for rel in tracked_text_files():
        path = ROOT / rel
        if not path.is_file():
            continue  # deleted in the working tree, not yet committed
        data = path.read_bytes()
        if b"\0" in data[:8192]:
            continue
        found += findings(rel, data.decode("utf-8", errors="replace"))
    assert found == [], "\n".join(found)


@pytest.mark.parametrize("line", [
    f"as measured in {_PERIOD} 9", f"This {_PERIOD}'s run", f"see {_TICKET} 12", f"{_TICKET}s 11/12",
    f"{_TICKET} #16", f"filed by the {_FILER}", f"({_NOTES}, section 4)",
    f"--acronym {_BESIDE}/data/acronym-flex", "copied from shared/data/acronym-flex/",
    f"--out {_SCRATCH}/antipodal_run",
])
def test_process_words_and_local_paths_are_found(line):
    assert findings(Path("x.md"), line)


@pytest.mark.parametrize("line", [
    f'@pytest.fixture(scope="{_PERIOD}")', f"built once per test {_PERIOD}", "known issues",
    "the shared backbone", "methods/common/ is shared", "an issue tracker", "tmp_path / 'x'",
    "tempfile.mkdtemp()", "runs/tmp/x", "in pos" + _PERIOD[1:] + " of the lock",
])
def test_ordinary_words_are_not_flagged(line):
    assert findings(Path("x.md"), line) == []
