"""Every relative link and image in README.md and docs/*.md resolves: the file exists and
an ``#anchor`` names a heading of the linked page (GitHub's heading ids)."""
from __future__ import annotations

import re
import unicodedata
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")


def prose_lines(text: str) -> list[str]:
    """The lines outside fenced code blocks, inline code spans removed."""
    lines, fenced = [], False
    for line in text.splitlines():
        if line.lstrip().startswith("```"):
            fenced = not fenced
            continue
        if not fenced:
            lines.append(re.sub(r"`[^`]*`", "", line))
    return lines


def slug(heading: str) -> str:
    """GitHub's id of a heading: markup dropped, lower case, punctuation removed, spaces
    to hyphens."""
    text = re.sub(r"[`*_]|<[^>]+>", "", heading).strip().lower()
    kept = "".join(c for c in text if c in " -" or unicodedata.category(c)[0] in "LNM")
    return kept.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    """The heading ids of a page, repeated headings numbered ``-1``, ``-2`` as GitHub does."""
    seen: dict[str, int] = {}
    ids = set()
    fenced = False
    for line in path.read_text().splitlines():
        if line.lstrip().startswith("```"):
            fenced = not fenced
        m = None if fenced else HEADING.match(line)
        if m:
            base = slug(m.group(2))
            n = seen.get(base, 0)
            seen[base] = n + 1
            ids.add(base if n == 0 else f"{base}-{n}")
    return ids


def links(path: Path) -> list[str]:
    return [m.group(1) for line in prose_lines(path.read_text()) for m in LINK.finditer(line)]


def test_slug_matches_github_for_the_headings_used_here():
    assert slug("Training: `walter train` (paper Figs. 8, 9)") == "training-walter-train-paper-figs-8-9"
    assert slug("Gaze: trackers, Eq. 11 and `walter eval-gaze` (paper Fig. 3B)") == \
        "gaze-trackers-eq-11-and-walter-eval-gaze-paper-fig-3b"
    assert slug("Scene spec (TOML)") == "scene-spec-toml"


def problems(page: Path) -> list[str]:
    """The relative links of ``page`` that do not resolve, one line each."""
    bad = []
    for target in links(page):
        if re.match(r"[a-z][a-z0-9+.-]*:", target):   # http:, https:, mailto:
            continue
        file_part, _, anchor = target.partition("#")
        dest = page if not file_part else (page.parent / file_part).resolve()
        if not dest.exists():
            bad.append(f"{page.name}: {target}: no file {dest}")
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            bad.append(f"{page.name}: {target}: no heading #{anchor} in {dest.name}")
    return bad


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_and_image_resolves(page):
    bad = problems(page)
    assert not bad, "\n".join(bad)


def test_broken_links_are_found(tmp_path):
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "a.png").write_bytes(b"")
    (tmp_path / "docs" / "p.md").write_text("# Page\n## Measured\n## Measured\n")
    page = tmp_path / "README.md"
    page.write_text("# Top\n[ok](#top) [ok](docs/p.md#measured-1) ![ok](docs/a.png)\n"
                    "[bad](#nope) [bad](docs/p.md#measured-2) ![bad](docs/b.png) "
                    "`[code](#nope)` [web](https://example.org/x)\n"
                    "```\n[fenced](#nope)\n```\n")
    assert [line.split(": ")[1] for line in problems(page)] == [
        "#nope", "docs/p.md#measured-2", "docs/b.png"]


def test_the_pages_have_links_to_check():
    assert len(links(ROOT / "README.md")) >= 3
