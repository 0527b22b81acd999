"""Every relative link in README.md and docs/**/*.md resolves: to a tracked file of the
repository, and, with a `#fragment`, to a heading of the target page (GitHub's anchors)."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
FENCE = re.compile(r"^\s*(```|~~~)")
INLINE_CODE = re.compile(r"`[^`]*`")


def anchor(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def headings(text: str) -> set[str]:
    """The anchors of a page's headings, with GitHub's -1, -2 suffixes for repeats."""
    seen: dict[str, int] = {}
    out = set()
    for line in prose_lines(text):
        match = re.match(r"#{1,6}\s+(.*?)\s*#*\s*$", line)
        if match:
            base = anchor(match.group(1))
            count = seen.get(base, 0)
            out.add(base if count == 0 else f"{base}-{count}")
            seen[base] = count + 1
    return out


def prose_lines(text: str) -> list[str]:
    """The lines outside fenced code blocks."""
    out, fenced = [], False
    for line in text.splitlines():
        if FENCE.match(line):
            fenced = not fenced
        elif not fenced:
            out.append(line)
    return out


def links(text: str) -> list[str]:
    """Link targets outside code (fenced blocks and inline `code`)."""
    return [m.group(1) for line in prose_lines(text) for m in LINK.finditer(INLINE_CODE.sub("", line))]


def broken(page: Path, root: Path, tracked: set[str] | None) -> list[str]:
    """'page: target (why)' for each relative link of `page` that does not resolve."""
    out = []
    text = page.read_text(encoding="utf-8")
    for target in links(text):
        if re.match(r"[a-z][a-z0-9+.-]*:", target):  # https:, mailto:
            continue
        path, _, fragment = target.partition("#")
        dest = (page.parent / path).resolve() if path else page.resolve()
        rel = dest.relative_to(root).as_posix() if dest.is_relative_to(root) else None
        if rel is None or not dest.exists():
            out.append(f"{page.relative_to(root)}: {target} (no such file)")
        elif tracked is not None and dest.is_file() and rel not in tracked:
            out.append(f"{page.relative_to(root)}: {target} (not tracked by git)")
        elif fragment and dest.suffix == ".md" and fragment not in headings(dest.read_text(encoding="utf-8")):
            out.append(f"{page.relative_to(root)}: {target} (no heading #{fragment})")
    return out


def _tracked() -> set[str] | None:
    try:
        listed = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True)
    except (OSError, subprocess.CalledProcessError):
        return None  # not a checkout: existence is all that can be checked
    return set(listed.stdout.decode().split("\0")) - {""}


def test_every_relative_link_in_the_docs_resolves():
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
    tracked = _tracked()
    if tracked is not None:
        pages = [p for p in pages if p.relative_to(ROOT).as_posix() in tracked]
    assert len(pages) > 5
    found = [line for page in pages for line in broken(page, ROOT, tracked)]
    assert found == [], "\n".join(found)


@pytest.mark.parametrize(("heading", "expected"), [
    ("`antipodal`: geometry alone", "antipodal-geometry-alone"),
    ("6. The SO(3) seam experiment", "6-the-so3-seam-experiment"),
    ("Flow-based baselines: EGF and BRIDGER", "flow-based-baselines-egf-and-bridger"),
    ("What you can rely on", "what-you-can-rely-on"),
])
def test_anchors_follow_github(heading, expected):
    assert anchor(heading) == expected


def test_broken_links_and_anchors_are_reported(tmp_path):
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "a.md").write_text("# A page\n\n## Some section\n")
    page = tmp_path / "README.md"
    page.write_text("[ok](docs/a.md#some-section) [self](#top) [gone](docs/b.md) "
                    "[bad](docs/a.md#nothing) `[code](x.md)` [web](https://example.org)\n"
                    "```\n[fenced](y.md)\n```\n# Top\n")
    found = broken(page, tmp_path.resolve(), None)
    assert found == ["README.md: docs/b.md (no such file)",
                     "README.md: docs/a.md#nothing (no heading #nothing)"]
    assert broken(page, tmp_path.resolve(), {"README.md"})[0] == "README.md: docs/a.md#some-section (not tracked by git)"
