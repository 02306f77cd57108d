"""Paper-style PNG figures: written, valid PNGs of a sensible size, not blank."""

from __future__ import annotations

import numpy as np
import pytest

from mjconsensus.plots import plot_trajectory
from mjconsensus.reference import simulate
from mjconsensus.scenarios import example1, example2, example3

imageio = pytest.importorskip("imageio.v2")

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("make, panels", [
    (lambda: example1(duration=2.0), 2),
    (lambda: example2(duration=2.0), 2),
    (lambda: example3(duration=30), 1),
])
def test_png_written(tmp_path, make, panels):
    sc = make()
    tr = simulate(sc)
    path = plot_trajectory(sc, tr, tmp_path / "figs" / f"{sc.name}.png")
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE
    img = imageio.imread(path)
    h, w = img.shape[:2]
    assert 900 <= w <= 1400, w  # 7 in at 150 dpi
    assert h > 300 * panels, h
    assert img[..., :3].std() > 10, "blank figure"


def test_status_in_title(tmp_path):
    sc = example1(duration=0.5)
    tr = simulate(sc).truncated(100, status="diverged", message="diverged at t = 0.099 s")
    path = plot_trajectory(sc, tr, tmp_path / "diverged.png", title="Example 1")
    assert path.stat().st_size > 10_000


def test_too_short_is_rejected(tmp_path):
    sc = example1(duration=0.5)
    tr = simulate(sc).truncated(1, status="diverged")
    with pytest.raises(ValueError, match="at least 2 samples"):
        plot_trajectory(sc, tr, tmp_path / "x.png")
    assert not (tmp_path / "x.png").exists()
    np.testing.assert_equal(len(tr.times), 1)


def test_title_says_the_status_and_the_seed():
    from mjconsensus.plots import _title

    sc = example1(duration=0.5)
    tr = simulate(sc).truncated(100, status="diverged", message="diverged at t = 0.099 s")
    assert "[diverged: diverged at t = 0.099 s]" in _title(sc, tr, "Example 1")
    ex3 = example3(duration=5)
    assert "seed 2014" in _title(ex3, simulate(ex3), None)  # SPEC: the seed in every output
    assert "seed" not in _title(sc, simulate(sc), None)


def test_pdf_and_svg_by_extension_and_others_refused(tmp_path):
    sc = example3(duration=10)
    tr = simulate(sc)
    assert plot_trajectory(sc, tr, tmp_path / "f.pdf").read_bytes()[:4] == b"%PDF"
    assert b"<svg" in plot_trajectory(sc, tr, tmp_path / "f.svg").read_bytes()[:500]
    with pytest.raises(ValueError, match=r"\.png, \.pdf or \.svg"):
        plot_trajectory(sc, tr, tmp_path / "f.jpg")
    assert not (tmp_path / "f.jpg").exists()
