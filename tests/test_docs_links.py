"""Every relative link of the README and of docs/*.md leads somewhere.

A link to a file or folder must name one that exists; a link with ``#anchor`` into a
Markdown file (or into its own page) must name one of that file's headings, by the slug
GitHub gives it. Links with a scheme (https:, mailto:) are not followed.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"

pytestmark = pytest.mark.skipif(
    not README.is_file() or not (ROOT / "docs").is_dir(),
    reason=f"README.md and docs/ are not next to tests/ in {ROOT} (tests copied without them)",
)

FENCE = re.compile(r"^(```|~~~)")
CODE_SPAN = re.compile(r"`[^`\n]*`")
# [text](target) and ![alt](target), an optional "title"; the text may span lines
LINK = re.compile(r"!?\[([^\]]*)\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")
SCHEME = re.compile(r"^[a-zA-Z][a-zA-Z0-9+.-]*:")


def _prose_lines(text: str) -> list[str]:
    """The lines outside fenced code blocks (code blocks hold neither links nor headings)."""
    out, fenced = [], False
    for line in text.splitlines():
        if FENCE.match(line.lstrip()):
            fenced = not fenced
            out.append("")
            continue
        out.append("" if fenced else line)
    return out


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: link text kept, markup and punctuation dropped,
    lower case, spaces to hyphens."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)
    text = re.sub(r"<[^>]+>", "", text)
    text = re.sub(r"[^\w\- ]", "", text.lower())
    return text.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    """The anchors of a Markdown file's headings; a repeated slug gets -1, -2, ..."""
    seen: dict[str, int] = {}
    out = set()
    for line in _prose_lines(path.read_text(encoding="utf-8")):
        m = HEADING.match(line)
        if not m:
            continue
        s = slug(m.group(2))
        n = seen.get(s, 0)
        seen[s] = n + 1
        out.add(s if n == 0 else f"{s}-{n}")
    return out


def links(path: Path) -> list[str]:
    prose = "\n".join(_prose_lines(path.read_text(encoding="utf-8")))
    prose = CODE_SPAN.sub("", prose)
    return [m.group(2) for m in LINK.finditer(prose)]


def broken_links(path: Path) -> list[str]:
    """Each relative link of ``path`` that leads nowhere, with the reason."""
    problems = []
    for target in links(path):
        if SCHEME.match(target):
            continue
        file_part, _, anchor = target.partition("#")
        dest = (path.parent / file_part).resolve() if file_part else path
        if not dest.exists():
            problems.append(f"{path.name}: {target}: no file {dest}")
            continue
        if anchor and dest.suffix == ".md" and dest.is_file() and anchor not in anchors(dest):
            problems.append(f"{path.name}: {target}: no heading '#{anchor}' in {dest.name}")
    return problems


PAGES = [README, *sorted((ROOT / "docs").glob("*.md"))]


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_relative_link_resolves(page: Path) -> None:
    assert broken_links(page) == []


def test_the_readme_links_every_docs_page() -> None:
    linked = {(README.parent / t.partition("#")[0]).resolve() for t in links(README)}
    missing = [p.name for p in PAGES[1:] if p.resolve() not in linked]
    assert missing == [], f"docs pages the README does not link: {missing}"


def test_the_check_finds_broken_links(tmp_path: Path) -> None:
    (tmp_path / "other.md").write_text("# A page\n\n## Its `part`: one (two)\n")
    page = tmp_path / "page.md"
    page.write_text(
        "# Top\n\n[fine](other.md#its-part-one-two) [self](#top) [web](https://example.org)\n"
        "[gone](missing.md) [bad anchor](other.md#nothing) [bad\nself](#nowhere)\n"
        "```\n[in code](not-checked.md)\n```\n`[span](not-checked.md)`\n"
    )
    problems = broken_links(page)
    assert [p.split(": ")[1] for p in problems] == [
        "missing.md", "other.md#nothing", "#nowhere"]


@pytest.mark.parametrize("heading, expected", [
    ("One study from one file: `kiteguard study`", "one-study-from-one-file-kiteguard-study"),
    ("Analysis: subset simulation (step A)", "analysis-subset-simulation-step-a"),
    ("Known issues of pythonfmu 0.7.0 and how kiteguard handles them",
     "known-issues-of-pythonfmu-070-and-how-kiteguard-handles-them"),
    ("Steps B and C on real upsets: the case study", "steps-b-and-c-on-real-upsets-the-case-study"),
    ("The paper's threshold predictors", "the-papers-threshold-predictors"),
    ("A [link](x.md) in it", "a-link-in-it"),
])
def test_slugs_are_githubs(heading: str, expected: str) -> None:
    assert slug(heading) == expected
