"""Read a rerun .rrd file back with rerun's own reader (shared by the recording tests)."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np
import rerun.chunk as rr_chunk


class Recording:
    """Every chunk of an .rrd file, by entity path (leading '/' dropped)."""

    def __init__(self, path: Path) -> None:
        reader = rr_chunk.RrdReader(path)
        self.blueprints = reader.blueprints()
        self.static: dict[str, dict] = defaultdict(dict)
        self.temporal: dict[str, list] = defaultdict(list)
        for ch in reader.store().stream():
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
