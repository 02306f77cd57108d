"""Paper-style figures of a run (PNG, PDF or SVG): Figs. 3 (arms), 6 (aircraft) and 7 (discrete).

Drawn from the trajectory alone with matplotlib's object API (a ``Figure`` and its Agg
canvas, no pyplot state), so it works headless and never touches a global backend.
"""

from __future__ import annotations

import textwrap
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from mjconsensus._util.files import atomic_output, is_stream
from mjconsensus.scenarios.types import Scenario
from mjconsensus.simulation.trajectory import Trajectory

__all__ = [
    "plot_trajectory",
    "trajectory_figure",
    "comparison_figure",
    "save_figure",
    "plot_format",
    "PLOT_FORMATS",
    "MAX_LEGEND_AGENTS",
]

PLOT_FORMATS = ("png", "pdf", "svg")  # what plot_trajectory writes; the file's extension chooses


def plot_format(path: str | Path) -> str:
    """The format the extension of ``path`` names, one of :data:`PLOT_FORMATS`; else ``ValueError``.

    A device or pipe without an extension (``/dev/null``, ``/dev/stdout``) gets PNG.
    """
    fmt = Path(path).suffix.lower().removeprefix(".")
    if not fmt and is_stream(path):
        return "png"
    if fmt not in PLOT_FORMATS:
        raise ValueError(f"expected a file name ending in .png, .pdf or .svg, got {Path(path).name!r}")
    return fmt


MAX_LEGEND_AGENTS = 10  # above this, a legend entry per agent would cover the axes


def _axes_grid(n_rows: int, height: float = 2.9) -> tuple[Figure, list]:
    fig = Figure(figsize=(7.0, 0.6 + height * n_rows), layout="constrained")
    axes = fig.subplots(n_rows, 1, sharex=True, squeeze=False)[:, 0]
    for ax in axes:
        ax.spines[["top", "right"]].set_visible(False)
        ax.grid(True, color="0.9", linewidth=0.7)
        ax.set_axisbelow(True)
        ax.tick_params(labelsize=9)
    return fig, list(axes)


def _panel(ax, t, values, labels, *, ylabel: str, tag: str, unit: str, discrete: bool) -> None:
    """One line per agent (tab10 colours, as in the recording) and the final mean, dashed.

    The legend names each agent only up to ``MAX_LEGEND_AGENTS`` agents; above, it has the mean only.
    """
    n = values.shape[1]
    named = n <= MAX_LEGEND_AGENTS
    for i in range(n):
        label = labels[i] if named else None
        if discrete:
            ax.plot(t, values[:, i], color=f"C{i}", linewidth=1.2, marker="o", markersize=2.0, label=label)
        else:
            ax.plot(t, values[:, i], color=f"C{i}", linewidth=1.4 if named else 0.8, label=label)
    final = float(np.mean(values[-1]))
    ax.axhline(final, color="0.35", linestyle="--", linewidth=0.9, label=f"mean at end: {final:.4g}{unit}")
    ax.set_ylabel(ylabel, fontsize=10)
    ax.set_xlim(t[0], t[-1])
    ax.legend(fontsize=8, ncol=2 if named and n > 3 else 1, loc="best", frameon=True, framealpha=0.9)
    ax.set_title(tag, loc="left", fontsize=10, fontweight="bold")


def _spread_panel(ax, t, components, *, discrete: bool, xlabel: str) -> None:
    """(last panel) the consensus error: ``max_i - min_i`` of each component against time, log scale.

    ``components``: ``(values (T, N), label with unit)`` pairs. A spread of exactly 0 is left out
    (it has no logarithm); the straight stretches show the rate of convergence.
    """
    for k, (values, label) in enumerate(components):
        s = values.max(axis=1) - values.min(axis=1)
        style = {"marker": "o", "markersize": 2.0} if discrete else {}
        ax.plot(t, np.where(s > 0, s, np.nan), color=f"C{k}", linewidth=1.3, label=label, **style)
    ax.set_yscale("log")
    ax.set_ylabel("spread max$_i$ − min$_i$ (unit of each)", fontsize=10)
    ax.set_xlim(t[0], t[-1])
    ax.legend(fontsize=8, ncol=2, loc="best", frameon=True, framealpha=0.9)
    ax.set_title("consensus error (log scale)", loc="left", fontsize=10, fontweight="bold")


def _title(scenario, tr: Trajectory, title: str | None) -> str:
    text = title if title is not None else (getattr(scenario, "description", "") or scenario.name)
    if tr.n_agents > MAX_LEGEND_AGENTS:
        text += f"  ({tr.n_agents} agents, no per-agent legend)"
    if getattr(scenario, "seed", None) is not None:  # random initial states: the figure says which
        text += f"  (random initial states, seed {scenario.seed})"
    if tr.status != "completed":
        text += f"  [{tr.status}: {tr.message}]" if tr.message else f"  [{tr.status}]"
    return textwrap.fill(text, width=92)


def plot_trajectory(
    scenario: Scenario, trajectory: Trajectory, path: str | Path, *, title: str | None = None, dpi: int = 150
) -> Path:
    """Save the scenario's paper-style figure of ``trajectory`` (:func:`trajectory_figure`);
    returns the path. The extension of ``path`` chooses the format: ``.png``, ``.pdf`` or
    ``.svg`` (:func:`plot_format`). Written whole or not at all (:func:`~mjconsensus._util.files.atomic_output`)."""
    fmt = plot_format(path)
    return save_figure(trajectory_figure(scenario, trajectory, title=title), path, dpi=dpi, fmt=fmt)


def save_figure(fig: Figure, path: str | Path, *, dpi: int = 150, fmt: str | None = None) -> Path:
    """Save ``fig`` whole or not at all (:func:`~mjconsensus._util.files.atomic_output`); the
    extension of ``path`` chooses the format unless ``fmt`` is given."""
    fmt = plot_format(path) if fmt is None else fmt
    with atomic_output(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format=fmt)
    return Path(path)


def comparison_figure(cases: Iterable[Any], *, orders: dict[str, float] | None = None, title: str = "") -> Figure:
    """MuJoCo against the exact reference: one panel per integrator, then the order.

    ``cases``: objects with ``integrator``, ``dt`` [s], ``times`` ``(T,)`` [s] and ``diff``
    ``(T, N)`` (the link-angle difference of each arm [rad]), as
    :class:`~mjconsensus.studies.compare.EngineDifference`. Each integrator's panel has one line
    per arm and dt (one colour per dt) on a log scale; the last panel has the largest difference
    against dt on log-log axes, with slopes 1 and 4 drawn for comparison. ``orders``: the
    observed slope per integrator, for the legend.
    """
    cases = list(cases)
    integrators = list(dict.fromkeys(c.integrator for c in cases))
    dts = sorted({c.dt for c in cases}, reverse=True)
    cols = 2 if len(integrators) > 1 else 1
    rows = -(-len(integrators) // cols)
    mosaic = [
        [integrators[r * cols + k] if r * cols + k < len(integrators) else "." for k in range(cols)]
        for r in range(rows)
    ]
    mosaic.append(["order"] * cols)
    fig = Figure(figsize=(4.6 * cols, 2.9 * (rows + 1) + 0.6), layout="constrained")
    axes = fig.subplot_mosaic(mosaic, sharex=False)
    shade = {dt: f"C{k}" for k, dt in enumerate(dts)}
    for integrator in integrators:
        ax = axes[integrator]
        for c in (c for c in cases if c.integrator == integrator):
            d = np.where(c.diff > 0, c.diff, np.nan)
            for i in range(d.shape[1]):
                label = f"dt = {c.dt * 1e3:g} ms" if i == 0 else None
                ax.plot(c.times, d[:, i], color=shade[c.dt], linewidth=0.8, alpha=0.85, label=label)
        ax.set_yscale("log")
        ax.set_title(f"{integrator}: one line per arm", loc="left", fontsize=10, fontweight="bold")
        ax.set_xlabel("time $t$ [s]", fontsize=9)
        ax.set_ylabel("$|q_{i,1}^{MuJoCo} - q_{i,1}^{ref}|$ [rad]", fontsize=9)
        ax.legend(fontsize=7.5, loc="lower right", frameon=True, framealpha=0.9)
    ax = axes["order"]
    markers = "osD^v"
    for k, integrator in enumerate(integrators):
        cs = sorted((c for c in cases if c.integrator == integrator), key=lambda c: c.dt)
        slope = (orders or {}).get(integrator)
        label = integrator + (f" (slope {slope:.2f})" if slope is not None else "")
        ax.plot([c.dt for c in cs], [c.max_diff for c in cs], marker=markers[k % 5], color=f"C{k + 4}", label=label)
    good = [c for c in cases if c.max_diff > 0]
    if good and len(dts) > 1:  # guides a third below the most and the least accurate case at the smallest dt
        dt0, x = min(dts), np.array([min(dts), max(dts)])
        at_dt0 = [c.max_diff for c in good if c.dt == dt0]
        for order, base, style in ((1, max(at_dt0, default=0), ":"), (4, min(at_dt0, default=0), "--")):
            if base > 0:
                y = base / 3 * (x / dt0) ** order
                ax.plot(x, y, color="0.4", linestyle=style, linewidth=0.9, label=f"slope {order}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("time step dt [s]", fontsize=9)
    ax.set_ylabel("largest difference [rad]", fontsize=9)
    ax.set_title("order: the largest difference against dt", loc="left", fontsize=10, fontweight="bold")
    ax.legend(fontsize=8, ncol=2, loc="best", frameon=True, framealpha=0.9)
    for a in axes.values():
        a.grid(True, color="0.9", linewidth=0.7)
        a.set_axisbelow(True)
        a.spines[["top", "right"]].set_visible(False)
        a.tick_params(labelsize=8)
    if title:
        fig.suptitle(textwrap.fill(title, width=100), fontsize=10.5)
    return fig


def trajectory_figure(scenario: Scenario, trajectory: Trajectory, *, title: str | None = None) -> Figure:
    """The scenario's paper-style figure of ``trajectory``:

    - robot arms (``trajectory.joints``): (a) link angles ``q_{i,1}(t)``, (b) rotor angles
      ``q_{i,2}(t)`` [rad] vs time [s], legends "arm 1".."arm N" (paper Fig. 3);
    - observer runs with an output matrix ``C``: (a) real outputs ``y_i = C x_i``, (b) estimated
      outputs ``C s_i``; for the paper's Example 2 (the scenario named ``example2``) in its
      words, the altitudes ``h_i`` of aircraft 1..4 (its attitude figure);
    - discrete time (Example 3): ``x_{i,1}[k]`` vs step ``k``;
    - otherwise ``x_{i,1}(t)``;

    and, last, the consensus error: the spread ``max_i - min_i`` of each state component (of each
    joint coordinate for arms) against time on a log scale. Every axis says its unit.

    Each panel but the last has a dashed line at the agents' mean value at the last sample. With more than
    ``MAX_LEGEND_AGENTS`` agents the legend has that line only, and the title says so.
    """
    tr = trajectory
    if len(tr.times) < 2:
        raise ValueError(f"trajectory needs at least 2 samples to plot, got {len(tr.times)}")
    t, N = tr.times, tr.n_agents
    C = getattr(scenario, "C", None)
    m = tr.states.shape[2]
    units = _units(scenario, tr, m)
    xlabel = "step $k$" if tr.discrete else "time $t$ [s]"
    if tr.joints is not None:
        labels = [f"arm {i + 1}" for i in range(N)]
        rows = [
            (tr.joints[:, :, 0], "link angle $q_{i,1}(t)$ [rad]", "(a) link angles", " rad"),
            (tr.joints[:, :, 2], "rotor angle $q_{i,2}(t)$ [rad]", "(b) rotor angles", " rad"),
        ]
        names = ("link angle", "link velocity", "rotor angle", "rotor velocity")
        spreads = [(tr.joints[:, :, k], f"{names[k]} [{u}]") for k, u in enumerate(("rad", "rad/s", "rad", "rad/s"))]
    elif tr.discrete:
        labels = [f"$x_{{{i + 1},1}}[k]$" for i in range(N)]
        rows = [(tr.states[:, :, 0], f"$x_{{i,1}}[k]$ {units[0]}", "first state component", "")]
    elif C is not None and tr.estimates is not None:
        c = np.ravel(np.asarray(C, float))
        aircraft = scenario.name == "example2"  # the paper's Example 2: y_i is the altitude h_i
        who, noun, sym = ("aircraft", "altitude", "$h_i$") if aircraft else ("agent", "output", "$y_i$")
        unit = "[m]" if aircraft else _output_unit(c, units)
        mean_unit = " m" if aircraft else ""
        labels = [f"{who} {i + 1}" for i in range(N)]
        rows = [
            (tr.states @ c, f"real {noun} {sym} {unit}", f"(a) real {noun}s", mean_unit),
            (tr.estimates @ c, f"estimated {noun} {sym} {unit}", f"(b) estimated {noun}s", mean_unit),
        ]
    else:
        labels = [f"agent {i + 1}" for i in range(N)]
        rows = [(tr.states[:, :, 0], f"$x_{{i,1}}(t)$ {units[0]}", "first state component", "")]
    if tr.joints is None:
        sub = "[k]" if tr.discrete else "(t)"
        spreads = [(tr.states[:, :, k], f"$x_{{i,{k + 1}}}{sub}$ {units[k]}") for k in range(m)]
    fig, axes = _axes_grid(len(rows) + 1)
    for ax, (values, ylabel, tag, unit) in zip(axes, rows):
        _panel(ax, t, values, labels, ylabel=ylabel, tag=tag, unit=unit, discrete=tr.discrete)
    _spread_panel(axes[-1], t, spreads, discrete=tr.discrete, xlabel=xlabel)
    axes[-1].set_xlabel(xlabel, fontsize=10)
    fig.suptitle(_title(scenario, tr, title), fontsize=10.5)
    return fig


# Example 2 in SI units (Slotine's aircraft model): x = (alpha, dalpha/dt, h, dh/dt).
_EXAMPLE2_UNITS = ("[rad]", "[rad/s]", "[m]", "[m/s]")


def _units(scenario, tr: Trajectory, m: int) -> list[str]:
    """The unit of each state component, as an axis label suffix."""
    if scenario.name == "example2" and m == len(_EXAMPLE2_UNITS):
        return list(_EXAMPLE2_UNITS)
    abstract = tr.discrete or scenario.kind == "chain"  # integrator chains: the paper gives no unit
    return ["(no unit)" if abstract else "(state units)"] * m


def _output_unit(c: np.ndarray, units: list[str]) -> str:
    """The unit of ``y = C x`` when ``C`` picks one component, else the state's."""
    picked = np.flatnonzero(c)
    return units[picked[0]] if len(picked) == 1 else "(output units)"
