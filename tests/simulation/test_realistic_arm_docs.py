"""What docs/robots.md and examples/robots/realistic_arm.toml say the realistic arm does is what it does.

The figures in the text are computed here from a run of the file (60 s on MuJoCo) and must
appear in both, as written (rounded to one decimal)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import mjconsensus as mc

ROOT = Path(__file__).resolve().parents[2]
FILE = ROOT / "examples" / "robots" / "realistic_arm.toml"


@pytest.fixture(scope="module")
def figures() -> dict[str, str]:
    res = mc.run(FILE)
    tr = res.trajectory
    assert res.engine == "mujoco" and tr.status == "completed" and tr.times[-1] == pytest.approx(60.0)
    q, dq = tr.joints[:, :, 0], tr.joints[:, :, 1]
    late = tr.times >= 20.0
    mean, spread = q.mean(axis=1), np.ptp(q, axis=1)
    speed = np.abs(dq[-1])
    return {
        "mean": f"{mean[late].min():.1f} to {mean[late].max():.1f} rad",
        "apart": f"{spread[late].min():.1f} to {spread[late].max():.1f} rad apart",
        "moving": f"{speed.min():.1f} to {speed.max():.1f} rad/s",
        "final": f"{spread[-1]:.1f} rad apart",
        "still moving": str(bool(speed.min() > 0.1)),
    }


def _flat(path: Path) -> str:
    """The text with comment marks and line breaks as single spaces."""
    return " ".join(line.lstrip("# ").strip() for line in path.read_text().splitlines())


@pytest.mark.parametrize("path", [FILE, ROOT / "docs" / "robots.md"], ids=lambda p: p.name)
@pytest.mark.slow
def test_the_text_says_what_the_run_does(figures, path):
    text = _flat(path)
    assert figures["still moving"] == "True"  # "nor comes to rest": every arm still moves at 60 s
    for key in ("mean", "apart", "moving", "final"):
        assert figures[key] in text, (key, figures[key])
    assert "come to rest where" not in text
