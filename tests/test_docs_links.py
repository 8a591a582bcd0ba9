"""Every relative link of README.md and docs/*.md names a file that exists, and every #anchor a heading there.

Anchors are GitHub's: the heading's text lower-cased, punctuation other than ``-`` and ``_`` dropped,
spaces made ``-``, a repeated heading numbered ``-1``, ``-2``...; headings inside code blocks are none.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from support import doc_pages

ROOT = Path(__file__).resolve().parents[1]
#: [text](target) outside code spans; images too
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def _unfenced(text: str) -> str:
    """The page without its fenced code blocks (a ``#`` line there is a comment, not a heading)."""
    return re.sub(r"^```.*?^```", "", text, flags=re.S | re.M)


def _prose(text: str) -> str:
    """The page without its code blocks and code spans (a link-like text there is code)."""
    return re.sub(r"`[^`\n]*`", "", _unfenced(text))


def slug(heading: str) -> str:
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def anchors(page: Path) -> set[str]:
    found, seen = set(), {}
    for line in _unfenced(page.read_text(encoding="utf-8")).splitlines():
        match = re.match(r"#{1,6} (.*)", line)
        if match:
            base = slug(match.group(1).replace("`", ""))
            n = seen.get(base, 0)
            seen[base] = n + 1
            found.add(base if n == 0 else f"{base}-{n}")
    return found


def links(page: Path) -> list[str]:
    return [t for t in LINK.findall(_prose(page.read_text(encoding="utf-8"))) if not re.match(r"[a-z]+:", t)]


def test_the_slug_is_githubs():
    assert slug("Compensation: calibrate compensate and calibrate.ik") == "compensation-calibrate-compensate-and-calibrateik"
    assert slug("Outputs (a contract)") == "outputs-a-contract"
    assert slug("robot.urdf") == "roboturdf"


def test_a_broken_link_is_found(tmp_path):
    page = tmp_path / "p.md"
    page.write_text("# Title\n\n[ok](#title) [bad](#nothing) [file](missing.md) `[code](x.md)`\n"
                    "```sh\n# not a heading\n```\n## The `calibrate.ik` API\n## Title\n")
    assert anchors(page) == {"title", "the-calibrateik-api", "title-1"}
    assert links(page) == ["#title", "#nothing", "missing.md"]
    with pytest.raises(AssertionError, match="#nothing.*missing.md"):
        test_every_relative_link_and_anchor_resolves(page)


@pytest.mark.parametrize("page", doc_pages(), ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_relative_link_and_anchor_resolves(page):
    broken = []
    for target in links(page):
        path, _, anchor = target.partition("#")
        file = (page.parent / path).resolve() if path else page
        if not file.exists():
            broken.append(f"{target}: no file {file}")
        elif anchor and (file.suffix != ".md" or anchor not in anchors(file)):
            broken.append(f"{target}: no heading #{anchor} in {file.name}")
    assert not broken, f"{page.name}: " + "; ".join(broken)


def test_every_docs_page_is_in_the_index():
    index = (ROOT / "docs" / "README.md").read_text(encoding="utf-8")
    missing = [p.name for p in sorted((ROOT / "docs").glob("*.md")) if p.name != "README.md" and f"]({p.name})" not in index]
    assert not missing, f"docs/README.md does not list {missing}"
