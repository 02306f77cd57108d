"""Read a rerun .rrd file back with rerun's own reader (shared by the recording tests).

A file saved by a ``rerun`` server that was killed has no footer; it is read up to its last
complete message (rerun warns about it).
"""

from __future__ import annotations

import warnings
from collections import defaultdict
from pathlib import Path

import numpy as np
import rerun.chunk as rr_chunk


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

    @property
    def entities(self) -> set[str]:
        return set(self.static) | set(self.temporal)

    def column(self, entity: str, component: str, timeline: str = "time"):
        """``(index values sorted, component values)`` over all temporal chunks of ``entity``."""
        batches = [rb for rb in self.temporal[entity] if component in rb.schema.names]
        assert batches, f"{entity} has no temporal {component}"
        idx = np.concatenate([rb.column(timeline).cast("int64").to_numpy() for rb in batches])
        vals = [v for rb in batches for v in rb.column(component).to_pylist()]
        order = np.argsort(idx, kind="stable")
        return idx[order], [vals[k] for k in order]

    def scalars(self, entity: str, timeline: str = "time"):
        idx, vals = self.column(entity, "Scalars:scalars", timeline)
        return idx, np.array([v[0] for v in vals])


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
    """Rows per entity (static and temporal, every chunk as written): what a stream carried.

    Leaves out ``__properties`` itself, rerun's own recording info (start time, name), which each
    kind of sink (a file, memory, a gRPC server) gets on its own; the package's properties
    (``__properties/mjconsensus``) are counted.
    """
    counts: dict[str, int] = defaultdict(int)
    for ch in _reader(path).stream():
        entity = ch.entity_path.lstrip("/")
        if entity != "__properties":
            counts[entity] += ch.num_rows
    return dict(counts)
