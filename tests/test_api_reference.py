"""The API reference in docs/reference/ is Markdown generated from the docstrings, readable on
GitHub without building the site, and up to date with them."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "api_reference.py"


@pytest.fixture(scope="module")
def script():
    """The script as a module, run in this process: it reads the docstrings of the package the
    tests import (this checkout under ``python -m pytest`` from its root, as the README and CI
    run it; the script itself puts the checkout first, and runs as a command in
    tests/test_examples.py)."""
    path = list(sys.path)
    spec = importlib.util.spec_from_file_location("api_reference_script", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)
    finally:
        sys.path[:] = path  # it puts this checkout first
    return module


def test_the_reference_pages_are_up_to_date_with_the_docstrings(script, capsys):
    assert script.main(["--check"]) == 0, capsys.readouterr().err


def test_the_pages_hold_the_docstrings_not_build_directives():
    for page in sorted((ROOT / "docs" / "reference").glob("*.md")):
        text = page.read_text()
        assert ":::" not in text, page.name  # a mkdocstrings stub shows nothing on GitHub
    outputs = (ROOT / "docs" / "reference" / "outputs.md").read_text()
    assert "### `render_frames(model: mujoco.MjModel, qpos_seq: np.ndarray, *, width: int = 640," in outputs
    assert "- `labels`: optional: each arm's number, drawn in every frame" in outputs  # an Args: entry
    public = (ROOT / "docs" / "reference" / "public.md").read_text()
    import mjconsensus as mc

    for name in mc.__all__:
        assert f"| `{name}` |" in public, name


def test_a_stale_page_is_named(tmp_path, script, capsys):
    """The pages as written (up to date: the test above; the script writing them: test_examples),
    one of them changed."""
    for page in (ROOT / "docs" / "reference").glob("*.md"):
        (tmp_path / page.name).write_text(page.read_text())
    (tmp_path / "theory.md").write_text("old\n")
    assert script.main(["--out", str(tmp_path), "--check"]) == 1
    err = capsys.readouterr().err
    assert "theory.md" in err and "outputs.md" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        p.name for p in (ROOT / "docs" / "reference").glob("*.md")
    )
