"""The README is a front page and its links, and the docs pages' links, work on GitHub.

``make docs`` (``mkdocs build --strict``) checks the site: links between pages, anchors and
the API reference. This test checks what the strict build does not see: the README (outside
the site) stays a front page of at most 200 lines, and every relative link or image in
README.md and in the pages under docs/ names a file that exists, as GitHub resolves it
(relative to the page, anchors and queries left off).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
DOCS = ROOT / "docs"
MAX_README_LINES = 200
#: The marker before each README block that tests/graph/test_ros2cli.py runs as written.
TESTED_BLOCK = "<!-- tests/graph/test_ros2cli.py runs this block as written -->"

#: An inline link or image: [text](target) or [text](target "title").
LINK = re.compile(r"!?\[(?:[^\]\\]|\\.)*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
FENCE = re.compile(r"^ {0,3}(```|~~~)")
CODE_SPAN = re.compile(r"(`+)(?:(?!\1).)+?\1")
SCHEME = re.compile(r"^[a-zA-Z][a-zA-Z0-9+.-]*:")


def pages() -> list[Path]:
    return [README, *sorted(DOCS.rglob("*.md"))]


def prose_lines(text: str) -> list[tuple[int, str]]:
    """(line number, line) outside fenced code blocks, with inline code spans removed."""
    out = []
    fence = None
    for number, line in enumerate(text.splitlines(), start=1):
        opened = FENCE.match(line)
        if fence is None and opened:
            fence = opened.group(1)
            continue
        if fence is not None:
            if line.strip().startswith(fence):
                fence = None
            continue
        out.append((number, CODE_SPAN.sub("", line)))
    return out


def relative_links(page: Path) -> list[tuple[int, str]]:
    """(line, target) of every link on the page that points into the repository."""
    links = []
    for number, line in prose_lines(page.read_text(encoding="utf-8")):
        for match in LINK.finditer(line):
            target = match.group(1)
            if SCHEME.match(target) or target.startswith("#"):
                continue
            links.append((number, target))
    return links


def test_readme_is_a_front_page() -> None:
    lines = README.read_text(encoding="utf-8").splitlines()
    assert len(lines) <= MAX_README_LINES, (
        f"README.md has {len(lines)} lines; at most {MAX_README_LINES}: move the rest to docs/"
    )


def test_readme_keeps_the_blocks_test_ros2cli_runs() -> None:
    parts = README.read_text(encoding="utf-8").split(TESTED_BLOCK)[1:]
    assert len(parts) == 2, "the quick start and the record/replay blocks"
    assert all(part.lstrip("\n").startswith("```bash\n") for part in parts)


@pytest.mark.parametrize("page", pages(), ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(page: Path) -> None:
    broken = []
    for number, target in relative_links(page):
        path = target.split("#", 1)[0].split("?", 1)[0]
        if not path:
            continue
        resolved = (page.parent / path).resolve()
        if not resolved.exists():
            broken.append(f"{page.relative_to(ROOT)}:{number}: {target}")
    assert not broken, "links to files that do not exist:\n" + "\n".join(broken)


def test_the_link_reader_sees_links() -> None:
    """The checks above are only as good as the reader: it finds links and images, and
    leaves out code."""
    text = (
        'See [a](a.md#x) and ![b](images/b.png "B"), [web](https://example.org), '
        "[anchor](#here).\n`[not](code.md)`\n```\n[not](fenced.md)\n```\n[c](../c.md)\n"
    )
    found = [t for _, line in prose_lines(text) for t in LINK.findall(line)]
    assert found == ["a.md#x", "images/b.png", "https://example.org", "#here", "../c.md"]
    assert len(relative_links(README)) >= 10
