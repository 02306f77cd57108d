"""The README and docs/: short front page, every page within two clicks, links that resolve,
and the Python examples they show run as written."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
README = ROOT / "README.md"
LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")


def _links(path: Path) -> list[str]:
    text = re.sub(r"```.*?```", "", path.read_text(), flags=re.S)  # not inside code blocks
    return [t for t in LINK.findall(text) if "://" not in t]


def _python_blocks(path: Path) -> list[str]:
    return re.findall(r"```python\n(.*?)```", path.read_text(), flags=re.S)


def test_the_readme_is_a_front_page():
    text = README.read_text()
    assert len(text.splitlines()) <= 150
    assert "docs/example1.png" in text and "import mjconsensus as mc" in text
    # the two set-up commands; the second is what .ci/run runs
    assert "pip install . && mjconsensus run example1" in text
    assert "pip install '.[test]' && python -m pytest -q" in text
    ci = (ROOT / ".ci" / "run").read_text()
    assert (
        "pip install --quiet '.[test]'" in ci and 'python -m pytest -q "$@"' in ci and "\nrun_suite || newest=$?" in ci
    )


@pytest.mark.parametrize("page", [README, *sorted(DOCS.rglob("*.md"))], ids=lambda p: str(p.relative_to(ROOT)))
def test_links_resolve_to_files_in_the_repository(page):
    for target in _links(page):
        resolved = (page.parent / target).resolve()
        assert resolved.exists(), f"{page.name} links to {target}, which does not exist"
        assert ROOT in resolved.parents, f"{page.name} links outside the repository: {target}"
    assert "SPEC" + ".md" not in page.read_text(), f"{page.name} cites a file the user does not have"


def test_every_page_is_within_two_clicks_of_the_readme():
    first = {(ROOT / t).resolve() for t in _links(README)}
    second = set(first)
    for page in first:
        if page.suffix == ".md":
            second |= {(page.parent / t).resolve() for t in _links(page)}
    pages = {p.resolve() for p in DOCS.rglob("*.md")}
    assert pages <= second, f"not reachable in two clicks: {sorted(str(p) for p in pages - second)}"


def test_docs_index_lists_every_page():
    listed = {(DOCS / t).resolve() for t in _links(DOCS / "index.md")}
    for page in DOCS.glob("*.md"):
        assert page == DOCS / "index.md" or page.resolve() in listed, f"docs/index.md does not list {page.name}"


def test_the_mkdocs_nav_has_every_page():
    nav = (ROOT / "mkdocs.yml").read_text()
    for page in DOCS.rglob("*.md"):
        assert str(page.relative_to(DOCS)) in nav, f"mkdocs.yml's nav lacks {page.relative_to(DOCS)}"


@pytest.mark.parametrize(
    "page", [README, DOCS / "python-api.md", DOCS / "scenario-files.md", DOCS / "environments.md"], ids=lambda p: p.name
)
@pytest.mark.slow
def test_the_python_examples_run_as_written(page, tmp_path, monkeypatch):
    """Each ```python block, in order, in a fresh folder (the scenario-files page loads a file
    called my_arms.toml: there it is that page's complete example)."""
    monkeypatch.chdir(tmp_path)
    if page.name == "scenario-files.md":
        text = page.read_text()
        example = next(b.split("```", 1)[0] for b in text.split("```toml\n")[1:] if 'name = "arms-random"' in b)
        (tmp_path / "my_arms.toml").write_text(example)
    blocks = _python_blocks(page)
    assert blocks
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, f"{page.name} example", "exec"), namespace)
    if page == README:
        assert (tmp_path / "out" / "example1.png").stat().st_size > 0 and (tmp_path / "out" / "example1.rrd").is_file()


def test_license_and_citation():
    assert "Apache License" in (ROOT / "LICENSE").read_text() and "Version 2.0" in (ROOT / "LICENSE").read_text()
    assert 'license = "Apache-2.0"' in (ROOT / "pyproject.toml").read_text()
    cff = (ROOT / "CITATION.cff").read_text()
    assert "Reaching a Consensus in Networks of High-Order Integral Agents under Switching Directed Topology" in cff
    for name in ("Cheng", "Hou", "Tan"):
        assert f"family-names: {name}" in cff
    import mjconsensus

    assert f'version: "{mjconsensus.__version__}"' in cff
