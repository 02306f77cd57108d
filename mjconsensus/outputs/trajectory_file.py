"""A run's trajectory as a table: one row per sample and agent, labelled columns with units.

:func:`trajectory_columns` names the columns of a run, :func:`write_trajectory` writes them as
Parquet (units in the schema's metadata), NumPy ``.npz`` (one array a column, and ``columns``
and ``units`` arrays) or CSV (units in the header: ``q_link [rad]``), picked by the extension.

The table is long: row ``t * N + i`` is sample ``t`` of agent ``i + 1``. Robot arms have
``time``, ``arm``, ``q_link``, ``dq_link``, ``q_rotor``, ``dq_rotor``, ``torque``, ``u``, ``sigma``,
the paper's state ``x1..x4`` and, where the arms' controllers measure inexactly, ``q_link_measured``;
with observers the estimate ``s1..s4``. Chains and LTI agents have ``time``, ``agent``,
``x1..xm``, ``u``, ``sigma`` and with an observer ``s1..sm``; discrete-time agents ``step``
instead of ``time`` and the observer's ``z1..zm``. ``sigma`` is the active graph, numbered from 1
as in the scenario files.

Parquet and CSV are written a block of samples at a time, so they need little memory beyond
the run's; ``.npz`` holds whole columns (:func:`table_bytes`).
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mjconsensus._util.files import atomic_output
from mjconsensus.simulation.trajectory import Trajectory

__all__ = ["FORMATS", "Column", "trajectory_columns", "write_trajectory", "table_bytes", "trajectory_format"]

FORMATS = (".parquet", ".npz", ".csv")
ROWS_PER_BLOCK = 1 << 16  # rows of a Parquet row group or a CSV block
ROBOT_STATE_UNITS = ("rad", "rad/s", "rad/s^2", "rad/s^3")  # x_i = (q, dq, d2q, d3q) of the link angle


@dataclass(frozen=True)
class Column:
    """One column of the table: its name, unit (``""``: none stated) and values ``(T, N)``."""

    name: str
    unit: str
    values: np.ndarray  # (T, N): per sample and agent (a per-sample value is repeated for each agent)

    @property
    def dtype(self) -> np.dtype:
        return self.values.dtype


def trajectory_format(path: str | Path) -> str:
    """The format ``path``'s extension picks (``.parquet``, ``.npz``, ``.csv``); ``ValueError`` for another."""
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise ValueError(f"expected a file name ending in {', '.join(FORMATS)}, got {Path(path).name!r}")
    return suffix


def trajectory_columns(tr: Trajectory) -> list[Column]:
    """The columns of ``tr`` in table order (see the module docstring)."""
    T, N = tr.inputs.shape
    robot = tr.joints is not None
    per_sample = lambda v: np.broadcast_to(np.asarray(v)[:, None], (T, N))  # a view: no copy per agent
    agents = np.broadcast_to(np.arange(1, N + 1, dtype=np.int64), (T, N))
    if tr.discrete:
        cols = [Column("step", "step", per_sample(np.asarray(tr.times).astype(np.int64))), Column("agent", "", agents)]
    else:
        cols = [
            Column("time", "s", per_sample(np.asarray(tr.times, float))),
            Column("arm" if robot else "agent", "", agents),
        ]
    m = tr.states.shape[2]
    if tr.joints is not None:
        for j, (name, unit) in enumerate(
            (("q_link", "rad"), ("dq_link", "rad/s"), ("q_rotor", "rad"), ("dq_rotor", "rad/s"))
        ):
            cols.append(Column(name, unit, tr.joints[:, :, j]))
        if tr.torques is not None:
            cols.append(Column("torque", "N m", tr.torques))
        if tr.measured is not None:
            cols.append(Column("q_link_measured", "rad", tr.measured))
    state_units = ROBOT_STATE_UNITS if robot else ("",) * m
    cols.append(Column("u", "rad/s^4" if robot else "", tr.inputs))
    cols.append(Column("sigma", "", per_sample(np.asarray(tr.graph_index, np.int64) + 1)))
    cols += [Column(f"x{j + 1}", state_units[j], tr.states[:, :, j]) for j in range(m)]
    if tr.estimates is not None:
        letter = "z" if tr.discrete else "s"
        cols += [Column(f"{letter}{j + 1}", state_units[j], tr.estimates[:, :, j]) for j in range(m)]
    return cols


def table_bytes(tr_samples: int, n_agents: int, n_columns: int, fmt: str) -> int:
    """Bytes :func:`write_trajectory` holds in memory besides the run: whole columns for ``.npz``,
    a block of rows otherwise."""
    rows = tr_samples * n_agents if fmt == ".npz" else min(tr_samples * n_agents, 2 * ROWS_PER_BLOCK)
    return rows * n_columns * 8


def write_trajectory(tr: Trajectory, path: str | Path, *, scenario: str = "") -> Path:
    """Write ``tr`` as a table to ``path`` (the format from its extension); written whole or not at all
    (:func:`~mjconsensus._util.files.atomic_output`). ``scenario``: its name, kept in the file's metadata."""
    fmt = trajectory_format(path)
    cols = trajectory_columns(tr)
    with atomic_output(path, suffix=fmt) as tmp:
        {".parquet": _parquet, ".npz": _npz, ".csv": _csv}[fmt](cols, tmp, scenario)
    return Path(path)


def _blocks(cols: list[Column]) -> Iterator[list[np.ndarray]]:
    """Each column's values over consecutive blocks of samples, flattened to rows."""
    T, N = cols[0].values.shape
    step = max(1, ROWS_PER_BLOCK // max(N, 1))
    for a in range(0, T, step):
        yield [np.ascontiguousarray(c.values[a : a + step]).reshape(-1) for c in cols]


def _arrow_blocks(cols: list[Column], names: list[str]) -> Iterator[Any]:
    import pyarrow as pa

    for block in _blocks(cols):
        yield pa.Table.from_arrays([pa.array(v) for v in block], names=names)


def _parquet(cols: list[Column], tmp: Path, scenario: str) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    units = {c.name: c.unit for c in cols}
    schema = pa.schema(
        [pa.field(c.name, pa.from_numpy_dtype(c.dtype), metadata={"unit": c.unit}) for c in cols],
        metadata={"units": json.dumps(units), "scenario": scenario, "layout": "one row per sample and agent"},
    )
    # no dictionaries: floats rarely repeat (measured: 5x faster to write, and smaller)
    with pq.ParquetWriter(tmp, schema, use_dictionary=False) as writer:
        for table in _arrow_blocks(cols, schema.names):
            writer.write_table(table.cast(schema))


def _npz(cols: list[Column], tmp: Path, scenario: str) -> None:
    arrays: dict[str, Any] = {c.name: np.ascontiguousarray(c.values).reshape(-1) for c in cols}
    arrays["columns"] = np.array([c.name for c in cols])
    arrays["units"] = np.array([c.unit for c in cols])
    arrays["scenario"] = np.array(scenario)
    with open(tmp, "wb") as f:
        np.savez(f, **arrays)


def _csv(cols: list[Column], tmp: Path, scenario: str) -> None:
    """Arrow's CSV writer: floats in their shortest form that reads back to the same float64."""
    import pyarrow.csv as pcsv

    header = [f"{c.name} [{c.unit}]" if c.unit and c.unit != c.name else c.name for c in cols]
    writer = None
    try:
        for table in _arrow_blocks(cols, header):
            if writer is None:
                writer = pcsv.CSVWriter(str(tmp), table.schema, write_options=pcsv.WriteOptions(quoting_style="none"))
            writer.write_table(table)
    finally:
        if writer is not None:
            writer.close()
