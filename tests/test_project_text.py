"""The project speaks only of itself: no tracked text file refers to how it was made (work
sessions, issue numbers, private notes) or to paths that exist on one machine only (a folder
beside the checkout, a scratch folder under the system's temporary directory). Sources are
cited by public name: a paper, a repository, a file."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# Each pattern is precise enough not to flag ordinary words ("issues" alone, "shared").
FORBIDDEN = {
    "a work session": re.compile(r"\bsessions?\b", re.IGNORECASE),
    "an issue number": re.compile(r"\bissues?\s*#?\d+", re.IGNORECASE),
    "the filer": re.compile(r"\bthe filer\b", re.IGNORECASE),
    "private methods notes": re.compile(r"\bmethods notes\b", re.IGNORECASE),
    "a folder beside the checkout": re.compile(r"\.\./shared\b|(?<![\w.-])shared/data/"),
    "a scratch path": re.compile(r"(?<![\w.])/tmp(?=/)"),
}
# Legitimate uses of the word "session": pytest's fixture scope and its test session.
ALLOWED = re.compile(r"""scope\s*=\s*["']session["']|\b(test|pytest) session\b""", re.IGNORECASE)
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
    "as measured in session 9", "This session's run", "see issue 12", "issues 11/12", "issue #16",
    "filed by the filer", "(methods notes, section 4)", "--acronym ../shared/data/acronym-flex",
    "copied from shared/data/acronym-flex/", "--out /tmp/antipodal_run",
])
def test_process_words_and_local_paths_are_found(line):
    assert findings(Path("x.md"), line)


@pytest.mark.parametrize("line", [
    '@pytest.fixture(scope="session")', "built once per test session", "known issues",
    "the shared backbone", "methods/common/ is shared", "an issue tracker", "tmp_path / 'x'",
    "tempfile.mkdtemp()", "runs/tmp/x", "in possession of the lock",
])
def test_ordinary_words_are_not_flagged(line):
    assert findings(Path("x.md"), line) == []
