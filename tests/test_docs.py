"""The README and docs/ as a user meets them: every link resolves, every reference from a help
text or an error message points at a section that exists, and the pages speak to users."""
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PAGES = [REPO / "README.md"] + sorted((REPO / "docs").glob("*.md"))
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
#: references written in source strings: docs/<page>.md or docs/<page>.md#<anchor>
DOC_REF = re.compile(r"docs/([\w.-]+\.md)(?:#([\w-]+))?")
README_REF = re.compile(r"README[,]? [\"']([^\"']+)[\"']")


def slug(heading: str) -> str:
    """GitHub's anchor of a markdown heading."""
    s = heading.strip().lower()
    s = re.sub(r"[^\w\- ]", "", s)
    return s.replace(" ", "-")


def anchors(page: Path) -> set[str]:
    out, fence = set(), False
    for line in page.read_text().splitlines():
        if line.startswith("```"):
            fence = not fence
        elif not fence and line.startswith("#"):
            base = slug(line.lstrip("#"))
            n = 0
            while (a := base if n == 0 else f"{base}-{n}") in out:
                n += 1
            out.add(a)
    return out


def headings(page: Path) -> set[str]:
    return {line.lstrip("#").strip() for line in page.read_text().splitlines() if line.startswith("#")}


def _links():
    for page in PAGES:
        for m in LINK.finditer(page.read_text()):
            target = m.group(1)
            if re.match(r"^[a-z]+:", target):
                continue  # http(s), mailto: not checked offline
            yield page, target


@pytest.mark.parametrize("page,target", list(_links()), ids=lambda v: str(v)[-40:])
def test_every_link_resolves(page, target):
    path, _, anchor = target.partition("#")
    dest = (page.parent / path).resolve() if path else page
    assert dest.exists(), f"{page.name}: link to {target}: {dest} does not exist"
    if anchor:
        assert dest.suffix == ".md" and anchor in anchors(dest), \
            f"{page.name}: link to {target}: no heading with anchor #{anchor} in {dest.name}"


def test_every_docs_page_is_linked_from_the_readme():
    readme = (REPO / "README.md").read_text()
    for page in PAGES[1:]:
        assert f"docs/{page.name}" in readme, f"docs/{page.name} is not linked from README.md"


def _sources():
    for root in ("tcpest", "cli"):
        yield from sorted((REPO / root).rglob("*.py"))


def test_references_in_sources_point_at_existing_sections():
    """Help texts, error messages and docstrings that send a user to the manual."""
    readme_heads = headings(REPO / "README.md")
    bad = []
    for f in _sources():
        text = f.read_text()
        for m in DOC_REF.finditer(text):
            page = REPO / "docs" / m.group(1)
            if not page.is_file():
                bad.append(f"{f.relative_to(REPO)}: docs/{m.group(1)} does not exist")
            elif m.group(2) and m.group(2) not in anchors(page):
                bad.append(f"{f.relative_to(REPO)}: docs/{m.group(1)} has no section #{m.group(2)}")
        for m in README_REF.finditer(text):
            if m.group(1) not in readme_heads:
                bad.append(f"{f.relative_to(REPO)}: README has no section {m.group(1)!r}")
    assert not bad, "\n".join(bad)


def test_readme_is_a_front_page():
    lines = (REPO / "README.md").read_text().splitlines()
    assert len(lines) <= 300, f"README.md has {len(lines)} lines; the manual belongs in docs/"
    assert lines[0].startswith("# ")
    text = "\n".join(lines)
    first_cmds = re.findall(r"```sh\n(.*?)\n```", text, re.S)[:2]
    assert "pip install ." in first_cmds[0] and "tcpest run" in first_cmds[0]
    assert "pip install '.[test]'" in first_cmds[1] and "pytest" in first_cmds[1]


def test_ci_runs_the_readme_test_command():
    readme = (REPO / "README.md").read_text()
    test_cmd = re.findall(r"```sh\n(.*?)\n```", readme, re.S)[1].strip()
    assert test_cmd in (REPO / ".ci" / "run").read_text()


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_pages_speak_to_users(page):
    text = page.read_text()
    assert not re.search(r"\bissues?\b", text, re.I), f"{page.name} speaks of issues"
    assert "../shared" not in text and "shared/" not in text, f"{page.name} points at ../shared"


def test_every_package_is_installed():
    """A plain `pip install .` (not editable) ships every package of the library."""
    import tomllib
    cfg = tomllib.loads((REPO / "pyproject.toml").read_text())
    listed = set(cfg["tool"]["setuptools"]["packages"])
    found = {".".join(p.relative_to(REPO).parent.parts) for p in (REPO / "tcpest").rglob("__init__.py")}
    assert found <= listed, f"packages missing from pyproject.toml: {sorted(found - listed)}"
