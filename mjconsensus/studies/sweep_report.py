"""What a sweep's table says: a figure of a metric over its axes, and the fraction that agreed.

- Over one axis: the metric against the axis, one line per value of a second axis (``y``)
  if one is given; the line is the median over the completed cases at each point (several
  cases share a point when other axes or random draws vary), the band their range. The cases
  that did not agree are marked above the lines at their own x, in their line's colour, one
  marker per reason (:func:`failure_reason`: the torque limit, another divergence, an error,
  still apart at the end), with the number of cases beside it where several share a mark;
  the legend names the reasons with their counts.
- Over two axes (``kind="heatmap"``): the median over the completed cases of each cell, with
  the fraction that agreed and the commonest reason written in every cell where not all did;
  grey: no value; the reasons with their counts below.

Each figure says what it shows: a title with the sweep file, what was swept and the metric,
axes with the field's unit (:func:`~mjconsensus.scenarios.fields.field_unit`: ``schedule.dwell
[s]``), and values that are not numbers as short labels (:func:`value_label`: ``roots -1 (x3)``
for ``{"roots": [-1.0, -1.0, -1.0]}``).

A metric is null where a run has none (``time_to_agreement_s`` of a case that never agreed),
and such cases count in the fractions only.

"Agreed" is the table's ``agreed`` column: the run completed and the link angles stayed within
the summary's agreement tolerance from some time to the end (robot arms), or the final spread
is below it (other agents). A numeric axis is drawn and tabled in ascending order of its
values; axes whose values are not numbers (lists, tables, strings) are placed at 0, 1, 2, ...
in the order of the sweep and labelled with their values.

The agreement table has a row per value of an axis; a numeric axis with more than
:data:`TABLE_BINS` values (a ``uniform`` or ``loguniform`` random axis: every case its own
value) has a row per bin instead, :data:`TABLE_BINS` bins of equal width between its least and
greatest value (of equal width in the logarithm where the values are positive and span more
than a factor of 100), each row naming its range.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
from matplotlib.figure import Figure

from mjconsensus._util.files import atomic_output
from mjconsensus.scenarios.fields import field_unit
from mjconsensus.studies.sweep_run import METADATA_KEY, read_results

__all__ = [
    "SweepTable",
    "load_sweep_table",
    "agreement_markdown",
    "sweep_figure",
    "write_figure",
    "default_metric",
    "value_label",
    "axis_label",
    "failure_reason",
    "KINDS",
    "TABLE_BINS",
]

KINDS = ("lines", "heatmap")
TABLE_BINS = 8  # rows of the agreement table for a numeric axis with more values than this
_LABELS = {
    "time_to_agreement_s": "time to agreement [s]",
    "spread": "final spread of the states",
    "spread_q_link": "final link-angle spread [rad]",
    "time_reached": "time reached [s]",
    "final_estimate_error": "final estimate error",
    "peak_torque": "peak torque [N m]",
}


class SweepTable:
    """A results table with its sweep's axes (from the file's metadata), as Python lists."""

    def __init__(self, table: pa.Table, *, source: str = "<table>"):
        meta = (table.schema.metadata or {}).get(METADATA_KEY)
        if meta is None:
            raise ValueError(f"{source}: not a table written by mjconsensus sweep (no sweep metadata)")
        try:
            self.meta = json.loads(meta)
        except (ValueError, UnicodeDecodeError):
            raise ValueError(
                f"{source}: the sweep metadata is not valid JSON (the file was changed or damaged)"
            ) from None
        axes = self.meta.get("axes") if isinstance(self.meta, dict) else None
        if not (isinstance(axes, list) and all(isinstance(a, str) and a in table.column_names for a in axes)):
            raise ValueError(
                f"{source}: the sweep metadata does not list the sweep's axes as columns of the table "
                "(the file was changed or damaged)"
            )
        missing = [c for c in ("status", "agreed") if c not in table.column_names]
        if missing:
            raise ValueError(f"{source}: not a results table written by mjconsensus sweep (no {missing[0]} column)")
        self.axes: list[str] = list(axes)
        self.columns = {name: table.column(name).to_pylist() for name in table.column_names}
        self.numeric = {
            name
            for name in table.column_names
            if pa.types.is_floating(table.schema.field(name).type) or pa.types.is_integer(table.schema.field(name).type)
        }
        self.source = source
        self.n = table.num_rows

    def values(self, axis: str) -> list:
        """The distinct values of ``axis``: ascending for a numeric axis, else in sweep order
        (first appearance by case number)."""
        seen: dict = {}
        for v in self.columns[axis]:
            seen.setdefault(_key(v), v)
        if axis in self.numeric:
            return sorted(v for v in seen.values() if v is not None)
        return list(seen.values())

    def check(self, name: str, *, what: str, numeric: bool = False, choices: list[str] | None = None) -> None:
        """``ValueError`` naming the option ``what`` unless ``name`` is a column (in ``choices``, numeric)."""
        pool = choices if choices is not None else list(self.columns)
        if name not in pool:
            raise ValueError(f"{what} {name!r}: expected one of {', '.join(pool) or '(none)'}")
        if numeric and name not in self.numeric:
            raise ValueError(f"{what} {name!r}: expected a numeric column")


def load_sweep_table(path: str | Path) -> SweepTable:
    """A sweep's results file (with the parts of a sweep still running or killed)."""
    path = Path(path)
    try:
        table = read_results(path)
    except FileNotFoundError as e:
        raise ValueError(str(e) if path.exists() else f"{path}: no such results file") from None
    except (pa.ArrowInvalid, OSError) as e:
        raise ValueError(f"{path}: not a readable Parquet file ({' '.join(str(e).split())})") from None
    return SweepTable(table, source=str(path))


def default_metric(t: SweepTable) -> str:
    """``time_to_agreement_s`` if some case has one, else ``spread``."""
    if any(v is not None for v in t.columns.get("time_to_agreement_s", [])):
        return "time_to_agreement_s"
    return "spread"


def _key(v):
    return json.dumps(v, sort_keys=True) if isinstance(v, (list, dict)) else v


def _positions(t: SweepTable, axis: str) -> tuple[dict, list[str] | None]:
    """Where each value of ``axis`` goes on its plot axis, and tick labels for non-numeric axes."""
    vals = t.values(axis)
    if axis in t.numeric:
        return {_key(v): float(v) for v in vals}, None
    return {_key(v): float(k) for k, v in enumerate(vals)}, [value_label(v) for v in vals]


def value_label(v: object) -> str:
    """A short label of an axis value: numbers as ``%g``; a list or table (or its JSON text, as the
    results file holds it) without quotes and brackets where it can, a repeated entry once with
    its count: ``{"roots": [-1.0, -1.0, -1.0]}`` -> ``roots -1 (x3)``, ``[1.0, 3.0, 3.0]`` -> ``[1, 3, 3]``."""
    if isinstance(v, str) and v.startswith(("[", "{")):
        try:
            return _short(json.loads(v))
        except json.JSONDecodeError:
            return v
    return _short(v)


def _short(v) -> str:
    if isinstance(v, dict):
        return ", ".join(f"{k} {_short(x)}" for k, x in v.items())
    if isinstance(v, list):
        if len(v) > 1 and all(_key(x) == _key(v[0]) for x in v):
            return f"{_short(v[0])} (x{len(v)})"
        return "[" + ", ".join(_short(x) for x in v) + "]"
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def axis_label(axis: str) -> str:
    """``axis`` with its unit from the field reference: ``schedule.dwell [s]``."""
    unit = field_unit(axis)
    return f"{axis} [{unit}]" if unit else axis


def failure_reason(status: str | None, message: str | None, agreed: bool | None) -> str | None:
    """Why a case did not agree, in a few words (None if it did): ``torque limit``, ``MuJoCo
    warning``, ``non-finite state``, ``diverged`` (other), ``error`` (the case raised),
    ``still apart`` (completed, but not within the agreement tolerance to the end), else its status."""
    if agreed:
        return None
    message = message or ""
    if status == "completed":
        return "still apart"
    if status == "diverged":
        if "exceeded the limit" in message:
            return "torque limit"
        if "MuJoCo" in message and "warning" in message.lower():
            return "MuJoCo warning"
        if "finite" in message:
            return "non-finite state"
        return "diverged"
    return status or "error"


_REASON_MARKERS = {
    "torque limit": "x",
    "diverged": "v",
    "non-finite state": "v",
    "MuJoCo warning": "D",
    "error": "s",
    "still apart": "o",
}


def agreement_markdown(t: SweepTable, axes: list[str], *, metric: str) -> str:
    """Per value of each axis (per bin of a numeric axis with many values, module docstring):
    cases, how many agreed, the fraction, the median metric over them."""
    lines = []
    for axis in axes:
        lines += [f"| {axis} | cases | agreed | fraction agreed | median {metric} |", "|---|---|---|---|---|"]
        for label, rows in _table_rows(t, axis):
            ok = [i for i in rows if t.columns["agreed"][i]]
            m = _metric_values(t, metric, rows)
            med = f"{np.median(m):.4g}" if m else "-"
            lines.append(f"| {label} | {len(rows)} | {len(ok)} | {len(ok) / len(rows):.2f} | {med} |")
        lines.append("")
    return "\n".join(lines)


def _table_rows(t: SweepTable, axis: str) -> list[tuple[str, list[int]]]:
    """The agreement table's rows for ``axis``: a label and the cases in it (none empty)."""
    vals = t.values(axis)
    col = t.columns[axis]
    if axis not in t.numeric or len(vals) <= TABLE_BINS:
        return [(value_label(v), [i for i in range(t.n) if _key(col[i]) == _key(v)]) for v in vals]
    lo, hi = float(vals[0]), float(vals[-1])
    if lo > 0 and hi / lo > 100:
        edges = np.geomspace(lo, hi, TABLE_BINS + 1)
    else:
        edges = np.linspace(lo, hi, TABLE_BINS + 1)
    which = np.clip(np.searchsorted(edges, [float(v) for v in col], side="right") - 1, 0, TABLE_BINS - 1)
    out = []
    for b in range(TABLE_BINS):
        rows = [i for i in range(t.n) if which[i] == b]
        if rows:
            close = "]" if b == TABLE_BINS - 1 else ")"
            out.append((f"[{edges[b]:.4g}, {edges[b + 1]:.4g}{close}", rows))
    return out


def _completed(t: SweepTable, metric: str, rows: list[int]) -> list[int]:
    """The completed cases among ``rows`` that have a value of the metric."""
    col, status = t.columns[metric], t.columns["status"]
    return [i for i in rows if status[i] == "completed" and col[i] is not None]


def _metric_values(t: SweepTable, metric: str, rows: list[int]) -> list[float]:
    return [t.columns[metric][i] for i in _completed(t, metric, rows)]


def sweep_figure(
    t: SweepTable, *, x: str, y: str | None = None, metric: str, kind: str = "lines", log: bool = False
) -> Figure:
    """The figure of the module docstring (``kind`` in :data:`KINDS`; a heat map needs ``y``);
    ``log``: the metric on a logarithmic scale (its positive values)."""
    t.check(x, what="--x", choices=t.axes)
    if y is not None:
        t.check(y, what="--y", choices=t.axes)
        if y == x:
            raise ValueError(f"--y {y!r}: expected an axis other than --x")
    t.check(metric, what="--metric", numeric=True, choices=[c for c in t.columns if c in t.numeric])
    if kind not in KINDS:
        raise ValueError(f"--kind {kind!r}: expected one of {', '.join(KINDS)}")
    if kind == "heatmap" and y is None:
        raise ValueError("--kind heatmap: expected --y, the second axis")
    fig = Figure(figsize=(7.6, 4.9), layout="constrained")
    xpos, xticks = _positions(t, x)
    label = _LABELS.get(metric, metric)
    reasons = _reasons(t)
    if kind == "heatmap":
        ax = fig.subplots()
        _heatmap(fig, ax, t, x, y, metric, label, log, reasons)
    else:
        groups = t.values(y) if y is not None else [None]
        failed = any(r is not None for r in reasons)
        grid = fig.add_gridspec(2, 1, height_ratios=[0.3 * min(len(groups), 10) + 0.4, 7] if failed else [0.001, 1])
        ax = fig.add_subplot(grid[1])  # fig.axes[0]: the metric; above it, a strip of the cases that did not agree
        strip = fig.add_subplot(grid[0], sharex=ax) if failed else None
        _lines(ax, strip, t, x, y, groups, metric, xpos, reasons)
        ax.set_ylabel(label)
        if log:
            ax.set_yscale("log")
        if xticks is not None:
            ax.set_xticks(sorted(xpos.values()), xticks, rotation=20, fontsize=8)
    ax.set_xlabel(axis_label(x))
    fig.suptitle(_title(t, x, y, label, reasons), fontsize=9)
    return fig


def _reasons(t: SweepTable) -> list[str | None]:
    """Each case's :func:`failure_reason` (None where it agreed)."""
    message = t.columns.get("message", [None] * t.n)
    return [failure_reason(t.columns["status"][i], message[i], t.columns["agreed"][i]) for i in range(t.n)]


def _reason_counts(reasons: list[str | None]) -> dict[str, int]:
    """How many cases failed for each reason, the commonest first."""
    counts: dict[str, int] = {}
    for r in reasons:
        if r is not None:
            counts[r] = counts.get(r, 0) + 1
    return dict(sorted(counts.items(), key=lambda rc: -rc[1]))


def _title(t: SweepTable, x: str, y: str | None, label: str, reasons: list[str | None]) -> str:
    """``gains_dwell.toml: time to agreement [s] over schedule.dwell [s] and gains; 30 cases, 18 did not agree``."""
    name = Path(str(t.meta.get("sweep_file", ""))).name or "sweep"
    over = axis_label(x) + (f" and {axis_label(y)}" if y is not None else "")
    bad = sum(r is not None for r in reasons)
    agreed = f"{bad} did not agree" if bad else "all agreed"
    return f"{name}: {label} over {over}\n{t.n} cases, {agreed}"


def _lines(ax, strip, t: SweepTable, x: str, y: str | None, groups: list, metric: str, xpos: dict, reasons) -> None:
    """The metric's lines on ``ax``; on ``strip`` (if any), a row per series of the cases that did not agree."""
    for k, g in enumerate(groups):
        color = f"C{k % 10}"
        rows = [i for i in range(t.n) if y is None or _key(t.columns[y][i]) == _key(g)]
        pts, lo, hi, med = [], [], [], []
        for xv in t.values(x):
            here = [i for i in rows if _key(t.columns[x][i]) == _key(xv)]
            vals = _metric_values(t, metric, here)
            if vals:
                pts.append(xpos[_key(xv)])
                lo.append(min(vals))
                hi.append(max(vals))
                med.append(float(np.median(vals)))
        name = None if y is None else f"{y} = {value_label(g)}"
        ax.plot(pts, med, marker="o", markersize=4, color=color, label=name)
        each = _completed(t, metric, rows)
        ax.plot(
            [xpos[_key(t.columns[x][i])] for i in each],
            [t.columns[metric][i] for i in each],
            ".",
            color=color,
            alpha=0.35,
            markersize=4,
        )  # every case, faint
        if len(pts) and any(a != b for a, b in zip(lo, hi)):
            ax.fill_between(pts, lo, hi, color=color, alpha=0.15, linewidth=0)
        if strip is not None:
            _failure_row(strip, t, x, xpos, rows, reasons, level=-k, color=color)
    counts = _reason_counts(reasons)
    for reason, count in counts.items():
        said = f"did not agree: {reason} ({count} of {t.n})"
        ax.plot([], [], _REASON_MARKERS.get(reason, "*"), color="0.25", mfc="none", mew=1.5, label=said)
    if strip is not None:
        strip.set_ylim(-len(groups) + 0.4, 0.9)
        strip.set_yticks([])
        strip.set_ylabel("did not\nagree", fontsize=7, rotation=0, ha="right", va="center", labelpad=4)
        strip.tick_params(axis="x", labelbottom=False)
        strip.set_facecolor("0.96")
    if y is not None or counts:
        ax.legend(fontsize=7, frameon=False, loc="upper left", bbox_to_anchor=(1.01, 1.0))


def _failure_row(strip, t: SweepTable, x: str, xpos: dict, rows: list[int], reasons, *, level: float, color) -> None:
    """One series' cases that did not agree, at their x: a marker per reason, the count beside it if more than one."""
    marks: dict[tuple, int] = {}
    for i in rows:
        if reasons[i] is not None:
            spot = (xpos[_key(t.columns[x][i])], reasons[i])
            marks[spot] = marks.get(spot, 0) + 1
    for (xv, reason), count in marks.items():
        strip.plot([xv], [level], _REASON_MARKERS.get(reason, "*"), color=color, markersize=7, mfc="none", mew=1.5)
        if count > 1:
            strip.annotate(
                f"{count}", (xv, level), xytext=(0, 5), textcoords="offset points", fontsize=6, color=color, ha="center"
            )  # above its marker: neighbouring x values stay clear


def _heatmap(fig, ax, t, x, y, metric, label, log: bool, reasons: list[str | None]) -> None:
    xs, ys = t.values(x), t.values(y)
    med = np.full((len(ys), len(xs)), np.nan)
    frac = np.zeros((len(ys), len(xs)))
    why: dict[tuple[int, int], str] = {}
    for a, yv in enumerate(ys):
        for b, xv in enumerate(xs):
            here = [i for i in range(t.n) if _key(t.columns[x][i]) == _key(xv) and _key(t.columns[y][i]) == _key(yv)]
            ok = [i for i in here if t.columns["agreed"][i]]
            vals = _metric_values(t, metric, here)
            frac[a, b] = len(ok) / len(here) if here else np.nan
            failed = [r for i in here if (r := reasons[i]) is not None]
            if failed:
                why[a, b] = max(set(failed), key=failed.count)  # the commonest
            if vals:
                med[a, b] = np.median(vals)
    ax.set_facecolor("0.85")  # no case agreed: grey
    from matplotlib.colors import LogNorm

    norm = LogNorm() if log and np.any(med > 0) else None
    shown = np.where(med > 0, med, np.nan) if norm else med
    image = ax.imshow(shown, origin="lower", aspect="auto", cmap="viridis", norm=norm)
    fig.colorbar(image, ax=ax, label=label)
    for a in range(len(ys)):
        for b in range(len(xs)):
            if (a, b) in why:  # not all agreed
                lines = [] if frac[a, b] == 0 else [f"{frac[a, b]:.2f} agreed"]
                text = "\n".join([*lines, why[a, b]])
                ax.text(b, a, text, ha="center", va="center", color="#c0392b", fontsize=6.5)
    ax.set_xticks(range(len(xs)), [value_label(v) for v in xs], rotation=20, fontsize=8)
    ax.set_yticks(range(len(ys)), [value_label(v) for v in ys], fontsize=8)
    ax.set_ylabel(axis_label(y))
    counts = _reason_counts(reasons)
    if counts:
        said = ", ".join(f"{r} {n}" for r, n in counts.items())
        ax.set_title(
            f"did not agree ({sum(counts.values())} of {t.n}; grey: none): {said}", fontsize=8, color="#c0392b"
        )


def write_figure(fig: Figure, path: str | Path) -> Path:
    """Save as PNG, PDF or SVG (by the extension) to ``path``, whole or not at all."""
    from mjconsensus.outputs.figures import plot_format

    path = Path(path)
    fmt = plot_format(path)
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format=fmt, dpi=130)
    return path
