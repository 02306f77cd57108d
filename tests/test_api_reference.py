"""The API reference in docs/reference/ is Markdown generated from the docstrings, readable on
GitHub without building the site, and up to date with them."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "api_reference.py"


@pytest.mark.slow
def test_the_reference_pages_are_up_to_date_with_the_docstrings():
    done = subprocess.run([sys.executable, str(SCRIPT), "--check"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr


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


@pytest.mark.slow
def test_a_stale_page_is_named(tmp_path):
    """The pages as written (up to date: the test above; the script writing them: test_examples),
    one of them changed."""
    for page in (ROOT / "docs" / "reference").glob("*.md"):
        (tmp_path / page.name).write_text(page.read_text())
    (tmp_path / "theory.md").write_text("old\n")
    done = subprocess.run(
        [sys.executable, str(SCRIPT), "--out", str(tmp_path), "--check"], capture_output=True, text=True
    )
    assert done.returncode == 1 and "theory.md" in done.stderr and "outputs.md" not in done.stderr
