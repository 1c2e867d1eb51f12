"""Every relative link in README.md and docs/**/*.md resolves: the file (or folder) it names
exists relative to the linking file, and a ``#anchor`` into a Markdown file names one of its
headings (GitHub's slugs) or an HTML ``id``/``name``. Each test lists every broken link at once.

Checked: inline links and images ``[text](target)`` / ``![alt](target)`` and reference
definitions ``[ref]: target``, outside fenced code blocks and inline code; targets with a
scheme (``http:``, ``https:``, ``mailto:`` …) are not checked."""

from __future__ import annotations

import re
from functools import lru_cache
from pathlib import Path
from urllib.parse import unquote

import pytest

from conftest import REPO

FENCE = re.compile(r"^\s*(```|~~~)")
INLINE_CODE = re.compile(r"(`+)(?:(?!\1).)+?\1")
# [text](target) or [text](target "title"); the text may hold one level of [..] (an image).
INLINE_LINK = re.compile(r"\[(?:[^\[\]]|\[[^\[\]]*\])*\]\(\s*<?([^()\s<>]+)>?(?:\s+(?:\"[^\"]*\"|'[^']*'))?\s*\)")
REFERENCE_DEF = re.compile(r"^\s{0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s+.*)?$")
SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")
ATX_HEADING = re.compile(r"^\s{0,3}(#{1,6})\s+(.*?)\s*#*\s*$")
HTML_ID = re.compile(r"<a\s[^>]*\b(?:name|id)\s*=\s*[\"']([^\"']+)[\"']", re.I)


def _outside_fences(text: str):
    """(line number, line) of the lines outside fenced code blocks."""
    fence = None
    for number, line in enumerate(text.splitlines(), 1):
        m = FENCE.match(line)
        if m:
            if fence is None:
                fence = m.group(1)
            elif line.strip().startswith(fence):
                fence = None
            continue
        if fence is None:
            yield number, line


def _prose_lines(text: str):
    """(line number, line) outside fenced code blocks, inline code spans blanked."""
    for number, line in _outside_fences(text):
        yield number, INLINE_CODE.sub(lambda c: " " * len(c.group(0)), line)


def github_slug(heading: str) -> str:
    """GitHub's anchor for a heading: the rendered text, lower case, punctuation dropped
    (letters, digits, ``_``, ``-`` and spaces kept), each space a hyphen."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)    # links and images: their text
    text = re.sub(r"<[^>]+>", "", text)                           # HTML tags
    text = text.replace("`", "")
    text = re.sub(r"(\*\*|__|\*)", "", text)                      # emphasis markers
    text = text.strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


@lru_cache(maxsize=None)
def anchors(path: Path) -> frozenset[str]:
    text = path.read_text(encoding="utf-8")
    seen: dict[str, int] = {}
    out = set()
    for _, line in _outside_fences(text):
        out.update(HTML_ID.findall(line))
        h = ATX_HEADING.match(line)
        if not h:
            continue
        slug = github_slug(h.group(2))
        n = seen.get(slug, 0)
        seen[slug] = n + 1
        out.add(slug if n == 0 else f"{slug}-{n}")
    return frozenset(out)


def links(path: Path):
    """(line number, target) of every link in a Markdown file."""
    for number, line in _prose_lines(path.read_text(encoding="utf-8")):
        for m in INLINE_LINK.finditer(line):
            yield number, m.group(1)
        m = REFERENCE_DEF.match(line)
        if m:
            yield number, m.group(1)


def broken_links(path: Path) -> list[str]:
    problems = []
    rel = path.relative_to(REPO)
    for number, target in links(path):
        if SCHEME.match(target):
            continue
        file_part, _, anchor = target.partition("#")
        dest = (path.parent / unquote(file_part)).resolve() if file_part else path
        if not dest.exists():
            problems.append(f"{rel}:{number}: {target} — no such file {dest.relative_to(REPO) if dest.is_relative_to(REPO) else dest}")
            continue
        if anchor and dest.is_file() and dest.suffix.lower() == ".md":
            if unquote(anchor).lower() not in anchors(dest):
                problems.append(f"{rel}:{number}: {target} — no heading #{anchor} in {dest.relative_to(REPO)}")
    return problems


DOCS = sorted((REPO / "docs").rglob("*.md"))


def test_the_docs_are_found():
    assert (REPO / "docs" / "BENCHMARKS.md") in DOCS and len(DOCS) >= 10


def test_the_slug_rules():
    assert github_slug("Your own film: the \"unknown film\" protocol of `shadowpose adapt`") == \
        "your-own-film-the-unknown-film-protocol-of-shadowpose-adapt"
    assert github_slug("Where the keypoints go: MQTT and MCAP (`run --mqtt`, `run --mcap`)") == \
        "where-the-keypoints-go-mqtt-and-mcap-run---mqtt-run---mcap"
    assert github_slug("The paper's comparison: MiniRes, AOD-Net and MBLLEN trained here") == \
        "the-papers-comparison-minires-aod-net-and-mbllen-trained-here"
    assert github_slug("int8: measured, not shipped") == "int8-measured-not-shipped"


def test_links_in_docs_resolve():
    problems = [p for doc in DOCS for p in broken_links(doc)]
    assert not problems, f"{len(problems)} broken link(s) in docs/:\n" + "\n".join(problems)


def test_links_in_the_readme_resolve():
    readme = REPO / "README.md"
    if not readme.exists():
        pytest.skip("no README.md")
    problems = broken_links(readme)
    assert not problems, f"{len(problems)} broken link(s) in README.md:\n" + "\n".join(problems)
