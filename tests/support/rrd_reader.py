"""Read a rerun .rrd file back with rerun's own reader (shared by the recording tests).

A file saved by a ``rerun`` server that was killed has no footer; it is read up to its last
complete message (rerun warns about it).

Both layouts of mjconsensus recordings are read. Since issue 23 the N agents of a quantity are
one entity with a batch of N scalars per sample (``arms/q_link``, ``agents/state/x1``), and the
spreads of all quantities one entity (``consensus/spread``, ``consensus/log10_spread``); before,
each agent's series and each spread was an entity of its own (``arms/arm_3/q_link``,
``consensus/spread_q_link``). Those older paths still name the same series here: a recording of
the batched layout answers them (in :attr:`Recording.entities`, :meth:`Recording.scalars`,
:func:`row_counts`) with the batch's column, found by the series' position (agents 1..N) or name
(spreads); a recording of the old layout has them as entities.
"""

from __future__ import annotations

import re
import warnings
from collections import defaultdict
from pathlib import Path

import numpy as np
import rerun.chunk as rr_chunk

from mjconsensus.outputs.recording import ROBOT_SPREADS

_NAMES = "SeriesLines:names"


class Recording:
    """Every chunk of an .rrd file, by entity path (leading '/' dropped)."""

    def __init__(self, path: Path) -> None:
        reader = _reader(path)
        self.blueprints = reader.blueprints()
        self.static: dict[str, dict] = defaultdict(dict)
        self.temporal: dict[str, list] = defaultdict(list)
        for ch in _chunks(reader):
            rb = ch.to_record_batch()
            entity = ch.entity_path.lstrip("/")
            if ch.is_static:
                for name in rb.schema.names:
                    if not name.startswith("rerun."):
                        self.static[entity][name] = rb.column(name).to_pylist()[-1]
            else:
                self.temporal[entity].append(rb)
        self.blueprint_text = ""
        if self.blueprints:
            for ch in reader.stream(store=self.blueprints[0]):
                rb = ch.to_record_batch()
                for name in rb.schema.names:
                    if ":" in name:  # data columns only (not row ids or the log_time index)
                        self.blueprint_text += str(rb.column(name).to_pylist())
        # previous layout's path -> (entity, column) in this recording's batches
        self.aliases = _aliases({e: v[_NAMES] for e, v in self.static.items() if _NAMES in v})

    @property
    def stored(self) -> set[str]:
        """The entities the file holds."""
        return set(self.static) | set(self.temporal)

    @property
    def entities(self) -> set[str]:
        """The entities the file holds, and the previous layout's path of every series in a batch."""
        return self.stored | set(self.aliases)

    def column(self, entity: str, component: str, timeline: str = "time"):
        """``(index values sorted, component values)`` over all temporal chunks of ``entity``."""
        batches = [rb for rb in self.temporal[entity] if component in rb.schema.names]
        assert batches, f"{entity} has no temporal {component}"
        idx = np.concatenate([rb.column(timeline).cast("int64").to_numpy() for rb in batches])
        vals = [v for rb in batches for v in rb.column(component).to_pylist()]
        order = np.argsort(idx, kind="stable")
        return idx[order], [vals[k] for k in order]

    def batches(self, entity: str, timeline: str = "time"):
        """``(index (T,), values (T, k))``: the ``k`` scalars of ``entity`` at each sample."""
        idx, vals = self.column(entity, "Scalars:scalars", timeline)
        widths = {len(v) for v in vals}
        assert len(widths) == 1, f"{entity}: batches of {sorted(widths)} scalars"
        return idx, np.array(vals, dtype=float).reshape(len(vals), widths.pop())

    def scalars(self, series: str, timeline: str = "time"):
        """``(index, values (T,))`` of one series: an entity of one scalar per sample, or a
        previous-layout path of a series that is now a column of a batch (:attr:`aliases`)."""
        if series in self.temporal:
            idx, v = self.batches(series, timeline)
            assert v.shape[1] == 1, f"{series} has {v.shape[1]} series; name one (e.g. arms/arm_1/q_link)"
            return idx, v[:, 0]
        entity, k = self.aliases[series]
        idx, v = self.batches(entity, timeline)
        return idx, v[:, k]

    def series_names(self, entity: str) -> list[str]:
        return list(self.static[entity][_NAMES])


def _aliases(names: dict[str, list[str]]) -> dict[str, tuple[str, int]]:
    """The previous layout's series paths, from each batched entity and its series' names."""
    labels = {f"x_{k}": f"x{k}" for k in range(1, 10)} | {label: key for key, label in ROBOT_SPREADS}
    out: dict[str, tuple[str, int]] = {}
    for entity, series in names.items():
        top, _, rest = entity.partition("/")
        if top in ("arms", "agents") and rest and not re.match(r"(arm|agent)_\d+/", rest):  # not the old layout
            one = "arm" if top == "arms" else "agent"
            for k in range(len(series)):
                out[f"{top}/{one}_{k + 1}/{rest}"] = (entity, k)
        elif entity in ("consensus/spread", "consensus/log10_spread"):
            for k, name in enumerate(series):
                m = re.fullmatch(r"(?:log10 )?spread of (.+)", name)
                if m and m.group(1) in labels:
                    out[f"{entity}_{labels[m.group(1)]}"] = (entity, k)
    return out


def _reader(path: Path):
    with warnings.catch_warnings():  # a server's file has no footer: expected, and read through
        warnings.filterwarnings("ignore", message="RRD file has no footer")
        return rr_chunk.RrdReader(path)


def _chunks(reader):
    try:
        return reader.store().stream()
    except RuntimeError:  # no footer: read the file through
        return reader.stream()


def row_counts(path: Path) -> dict[str, int]:
    """Rows per entity (static and temporal, every chunk as written): what a stream carried; the
    previous layout's path of a series in a batch counts its entity's rows (module docstring).

    Leaves out ``__properties`` itself, rerun's own recording info (start time, name), which each
    kind of sink (a file, memory, a gRPC server) gets on its own; the package's properties
    (``__properties/mjconsensus``) are counted.
    """
    counts: dict[str, int] = defaultdict(int)
    names: dict[str, list[str]] = {}
    for ch in _reader(path).stream():
        entity = ch.entity_path.lstrip("/")
        if entity != "__properties":
            counts[entity] += ch.num_rows
        if ch.is_static:
            rb = ch.to_record_batch()
            if _NAMES in rb.schema.names:
                names[entity] = rb.column(_NAMES).to_pylist()[-1]
    for alias, (entity, _) in _aliases(names).items():
        counts[alias] = counts[entity]
    return dict(counts)
