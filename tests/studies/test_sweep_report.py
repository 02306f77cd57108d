"""sweep-report's figure and table on axes whose values do not come in ascending order."""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa
import pytest

from mjconsensus.studies.sweep_report import (
    TABLE_BINS,
    SweepTable,
    agreement_markdown,
    failure_reason,
    sweep_figure,
    value_label,
)
from mjconsensus.studies.sweep_run import METADATA_KEY


def _table(columns: dict, axes: list[str]) -> SweepTable:
    meta = {METADATA_KEY: json.dumps({"axes": axes, "sweep_file": "s.toml"})}
    return SweepTable(pa.table(columns).replace_schema_metadata(meta))


def _cases(x: list[float], *, repeat: int = 1) -> SweepTable:
    """Cases at ``x`` (in that order), each ``repeat`` times, with time to agreement 2 x + k (k = 0..repeat-1)."""
    xs = [v for v in x for _ in range(repeat)]
    metric = [2.0 * v + k for v in x for k in range(repeat)]
    n = len(xs)
    return _table({"x": xs, "status": ["completed"] * n, "agreed": [True] * n, "time_to_agreement_s": metric}, ["x"])


def test_a_line_and_its_band_follow_the_axis_in_ascending_order():
    x = [0.7, 0.1, 0.9, 0.3, 0.5]  # as a random axis draws them
    t = _cases(x, repeat=2)
    fig = sweep_figure(t, x="x", metric="time_to_agreement_s", kind="lines")
    line = fig.axes[0].lines[0]  # the medians
    np.testing.assert_array_equal(line.get_xdata(), sorted(x))
    np.testing.assert_array_equal(line.get_ydata(), [2.0 * v + 0.5 for v in sorted(x)])
    (band,) = fig.axes[0].collections  # the range at each point: from the least x to the greatest
    xs = band.get_paths()[0].vertices[:, 0]
    assert xs.min() == min(x) and xs.max() == max(x)


def test_the_table_rows_are_in_ascending_order_of_a_numeric_axis():
    t = _cases([3.0, 1.0, 2.0])
    rows = [line.split(" | ")[0] for line in agreement_markdown(t, ["x"], metric="time_to_agreement_s").splitlines()]
    assert rows[2:5] == ["| 1", "| 2", "| 3"]


def test_a_continuous_random_axis_is_binned_in_the_table():
    x = list(np.random.default_rng(3).uniform(0.0, 8.0, 40))
    x[0], x[1] = 0.0, 8.0  # the ends, so that the bins are [0, 1), [1, 2), ... [7, 8]
    text = agreement_markdown(_cases(x), ["x"], metric="time_to_agreement_s")
    body = text.splitlines()[2:]
    assert len(body) <= TABLE_BINS
    counts = [int(line.split(" | ")[1]) for line in body]
    assert sum(counts) == 40
    expected = np.bincount(np.minimum(np.floor(x).astype(int), 7), minlength=8)
    assert counts == [c for c in expected if c]
    assert body[0].startswith("| [0, 1) |") and body[-1].startswith("| [7, 8] |")


def _failing() -> SweepTable:
    """Two series over schedule.dwell: series A fails at 0.1 s (the torque limit), series B is
    still apart at 0.1 s and at 0.4 s (twice there); every other case agrees."""
    A, B = json.dumps({"roots": [-1.0, -1.0, -1.0]}), json.dumps({"a": [1.0, 3.0, 3.0]})
    rows = [(A, 0.1, "diverged", "diverged at t = 1 s: a torque of 2000 N m exceeded the limit of 1000 N m", False)]
    rows += [(A, d, "completed", "", True) for d in (0.2, 0.4)]
    rows += [(B, 0.1, "completed", "", False), (B, 0.2, "completed", "", True)]
    rows += [(B, 0.4, "completed", "", False), (B, 0.4, "completed", "", False)]
    cols = {
        "gains": [r[0] for r in rows],
        "schedule.dwell": [r[1] for r in rows],
        "status": [r[2] for r in rows],
        "message": [r[3] for r in rows],
        "agreed": [r[4] for r in rows],
        "time_to_agreement_s": [5.0 + 10 * r[1] if r[4] else None for r in rows],
    }
    return _table(cols, ["gains", "schedule.dwell"])


def test_failures_are_marked_per_series_at_their_own_x_with_their_reason():
    fig = sweep_figure(_failing(), x="schedule.dwell", y="gains", metric="time_to_agreement_s", kind="lines")
    main, strip = fig.axes[0], fig.axes[1]
    marks = {
        (float(line.get_xdata()[0]), float(line.get_ydata()[0]), line.get_marker(), line.get_color())
        for line in strip.lines
    }
    assert marks == {(0.1, 0.0, "x", "C0"), (0.1, -1.0, "o", "C1"), (0.4, -1.0, "o", "C1")}
    counts = [(a.get_text(), a.xy) for a in strip.texts]
    assert counts == [("2", (0.4, -1.0))]  # two cases of series B share a mark
    legend = [t.get_text() for t in main.get_legend().get_texts()]
    assert legend == [
        "gains = roots -1 (x3)",
        "gains = a [1, 3, 3]",
        "did not agree: still apart (3 of 7)",
        "did not agree: torque limit (1 of 7)",
    ]


def test_the_axes_have_units_and_readable_values_and_the_title_says_what_is_shown():
    t = _failing()
    fig = sweep_figure(t, x="schedule.dwell", y="gains", metric="time_to_agreement_s", kind="lines")
    assert fig.axes[0].get_xlabel() == "schedule.dwell [s]"
    assert fig.axes[0].get_ylabel() == "time to agreement [s]"
    title = fig.get_suptitle()
    assert title == "s.toml: time to agreement [s] over schedule.dwell [s] and gains\n7 cases, 4 did not agree"
    heat = sweep_figure(t, x="gains", y="schedule.dwell", metric="time_to_agreement_s", kind="heatmap")
    ax = heat.axes[0]
    assert [x.get_text() for x in ax.get_xticklabels()] == ["roots -1 (x3)", "a [1, 3, 3]"]
    assert ax.get_ylabel() == "schedule.dwell [s]" and ax.get_xlabel() == "gains"
    cells = {(tx.get_position(), tx.get_text()) for tx in ax.texts}
    # cell (x, y): (gains A, 0.1 s) torque limit; (gains B, 0.1 s) still apart; (B, 0.4 s) still apart
    assert cells == {((0, 0), "torque limit"), ((1, 0), "still apart"), ((1, 2), "still apart")}
    assert ax.get_title() == "did not agree (4 of 7; grey: none): still apart 3, torque limit 1"


def test_the_table_names_list_and_table_values_readably():
    text = agreement_markdown(_failing(), ["gains"], metric="time_to_agreement_s")
    assert [line.split(" | ")[0] for line in text.splitlines()[2:4]] == ["| roots -1 (x3)", "| a [1, 3, 3]"]


@pytest.mark.parametrize(
    "value, label",
    [
        ('{"roots":[-1.0,-1.0,-1.0]}', "roots -1 (x3)"),
        ('{"a": [1.0, 3.0, 3.0]}', "a [1, 3, 3]"),
        ("[-2.0, -2.5, -3.0, -3.5]", "[-2, -2.5, -3, -3.5]"),
        ("[[1, 2], [2, 3]]", "[[1, 2], [2, 3]]"),
        ("mujoco", "mujoco"),
        (0.05, "0.05"),
        (True, "true"),
        ("[not json", "[not json"),
    ],
)
def test_value_labels(value, label):
    assert value_label(value) == label


@pytest.mark.parametrize(
    "status, message, agreed, reason",
    [
        ("completed", "", True, None),
        ("completed", "", False, "still apart"),
        ("diverged", "diverged at t = 1 s: a torque of 2000 N m exceeded the limit of 1000 N m", False, "torque limit"),
        ("diverged", "diverged at t = 2 s: the state is not finite", False, "non-finite state"),
        ("error", "ValueError: x", None, "error"),
    ],
)
def test_failure_reasons(status, message, agreed, reason):
    assert failure_reason(status, message, agreed) == reason
