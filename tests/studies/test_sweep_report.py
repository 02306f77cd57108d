"""sweep-report's figure and table on axes whose values do not come in ascending order."""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa

from mjconsensus.studies.sweep_report import TABLE_BINS, SweepTable, agreement_markdown, sweep_figure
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
