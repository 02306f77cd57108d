"""Paper-style PNG figures: written, valid PNGs of a sensible size, not blank."""

from __future__ import annotations

import numpy as np
import pytest

from mjconsensus.outputs.figures import plot_trajectory
from mjconsensus.scenarios.examples import example1, example2, example3
from mjconsensus.simulation.reference import simulate

imageio = pytest.importorskip("imageio.v2")

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    "make, panels",
    [
        (lambda: example1(duration=2.0), 2),
        (lambda: example2(duration=2.0), 2),
        (lambda: example3(duration=30), 1),
    ],
)
@pytest.mark.slow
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


@pytest.mark.slow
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
    from mjconsensus.outputs.figures import _title

    sc = example1(duration=0.5)
    tr = simulate(sc).truncated(100, status="diverged", message="diverged at t = 0.099 s")
    assert "[diverged: diverged at t = 0.099 s]" in _title(sc, tr, "Example 1")
    ex3 = example3(duration=5)
    assert "seed 2014" in _title(ex3, simulate(ex3), None)  # docs/paper.md: the seed in every output
    assert "seed" not in _title(sc, simulate(sc), None)


@pytest.mark.slow
def test_pdf_and_svg_by_extension_and_others_refused(tmp_path):
    sc = example3(duration=10)
    tr = simulate(sc)
    assert plot_trajectory(sc, tr, tmp_path / "f.pdf").read_bytes()[:4] == b"%PDF"
    assert b"<svg" in plot_trajectory(sc, tr, tmp_path / "f.svg").read_bytes()[:500]
    with pytest.raises(ValueError, match=r"\.png, \.pdf or \.svg"):
        plot_trajectory(sc, tr, tmp_path / "f.jpg")
    assert not (tmp_path / "f.jpg").exists()


def _legend_texts(fig):
    return [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()]


@pytest.mark.slow
def test_only_example2_is_labelled_aircraft_and_altitude():
    from dataclasses import replace

    from mjconsensus.outputs.figures import trajectory_figure

    ex2 = example2(duration=1.0)
    fig = trajectory_figure(ex2, simulate(ex2))
    assert "aircraft 1" in _legend_texts(fig) and "real altitude $h_i$ [m]" in [ax.get_ylabel() for ax in fig.axes]
    other = replace(ex2, name="my-lti", description="four LTI agents")
    fig = trajectory_figure(other, simulate(other))
    texts = _legend_texts(fig) + [ax.get_ylabel() for ax in fig.axes] + [ax.get_title(loc="left") for ax in fig.axes]
    assert "agent 1" in texts and "real output $y_i$ (state units)" in texts
    assert not any("aircraft" in s or "altitude" in s for s in texts)


@pytest.mark.parametrize(
    "make, units",
    [
        (lambda: example1(duration=5.0), ["[rad]", "[rad/s]", "[rad]", "[rad/s]"]),
        (lambda: example2(duration=5.0), ["[rad]", "[rad/s]", "[m]", "[m/s]"]),
        (lambda: example3(duration=20), ["(no unit)"] * 4),
    ],
)
def test_last_panel_is_the_spread_on_a_log_scale_with_units(make, units):
    """The consensus error: one line per state component (joint coordinate for arms), its
    spread max_i - min_i at each sample, on a log axis; every axis says its unit."""
    from mjconsensus.outputs.figures import trajectory_figure

    sc = make()
    tr = simulate(sc)
    fig = trajectory_figure(sc, tr)
    ax = fig.axes[-1]
    assert ax.get_yscale() == "log" and ax.get_title(loc="left") == "consensus error (log scale)"
    lines = ax.get_lines()
    assert [line.get_label().rsplit(" ", 1)[-1] for line in lines] == [u.rsplit(" ", 1)[-1] for u in units]
    values = tr.joints[:, :, [0, 1, 2, 3]] if tr.joints is not None else tr.states
    for k, line in enumerate(lines):
        want = values[:, :, k].max(axis=1) - values[:, :, k].min(axis=1)
        got = np.asarray(line.get_ydata(), float)
        np.testing.assert_array_equal(np.isnan(got), want == 0)  # an exact agreement has no logarithm
        np.testing.assert_allclose(got[want > 0], want[want > 0], rtol=1e-12)
    for a in fig.axes:
        assert a.get_ylabel().endswith(("]", ")")), a.get_ylabel()
    assert fig.axes[-1].get_xlabel() in ("time $t$ [s]", "step $k$")


@pytest.mark.slow
def test_many_agents_draw_without_a_per_agent_legend_and_without_layout_warnings(tmp_path):
    import warnings

    from mjconsensus.outputs.figures import MAX_LEGEND_AGENTS, trajectory_figure
    from mjconsensus.scenarios import loader as config

    n = 200
    edges = ", ".join(f"[{i + 1}, {i}]" for i in range(1, n))
    sc = config.loads(
        f'duration = 0.5\ndt = 0.01\n[agent]\nkind = "chain"\ncount = {n}\norder = 2\n[gains]\na = [1.0]\n'
        f'[[graphs]]\nedges = [{edges}]\n[schedule]\nkind = "periodic"\ndwell = 0.1\n'
        '[initial]\nx = "random"\nseed = 1\nrange = [-1.0, 1.0]\n'
    )
    tr = simulate(sc)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # matplotlib's "constrained_layout not applied" among them
        fig = trajectory_figure(sc, tr)
        plot_trajectory(sc, tr, tmp_path / "many.png")
    assert not any(t.startswith("agent") for t in _legend_texts(fig))
    assert f"{n} agents, no per-agent legend" in fig.get_suptitle()
    few = example2(duration=1.0)
    # two panels with a line per aircraft and the mean, then the spread of each of the 4 components
    assert len(_legend_texts(trajectory_figure(few, simulate(few)))) == 2 * (few.n_agents + 1) + 4
    assert MAX_LEGEND_AGENTS == 10
