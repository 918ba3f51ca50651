"""Read a daemon's .rrd back: one ``Scalars`` series per entity, indexed by a timeline.

Small on purpose (tests and quick checks); it reads the chunks with ``rerun.chunk.RrdReader``
and needs nothing beyond pyarrow. Rows are sorted by the chosen index.

    log = RrdLog.load("session.rrd")
    ticks, flags = log.series("robot/flags")            # (n,), (n, 6)
    log.index_values("robot/flags")                      # the tick numbers
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

_SCALARS = "Scalars:scalars"


@dataclass(frozen=True)
class Series:
    """One entity's Scalars over one timeline: ``index`` (n,) and ``values`` (n, k)."""

    index: np.ndarray
    values: np.ndarray

    def __len__(self) -> int:
        return int(self.index.shape[0])


class RrdLog:
    """The Scalars of every entity of the first recording in an .rrd, per timeline."""

    def __init__(self, path: Path, rows: dict[str, dict[str, list[tuple[int, list[float]]]]]) -> None:
        self.path = path
        self._rows = rows

    @classmethod
    def load(cls, path: str | Path) -> "RrdLog":
        from rerun.chunk import RrdReader

        path = Path(path)
        rows: dict[str, dict[str, list[tuple[int, list[float]]]]] = {}
        for chunk in RrdReader(path).stream():
            if chunk.is_static:
                continue
            batch = chunk.to_record_batch()
            names = batch.schema.names
            if _SCALARS not in names:
                continue
            values = batch.column(names.index(_SCALARS)).to_pylist()
            entity = chunk.entity_path.lstrip("/")
            for timeline in chunk.timeline_names:
                col = batch.column(names.index(timeline))
                idx = col.cast("int64").to_pylist()
                per = rows.setdefault(entity, {}).setdefault(timeline, [])
                per.extend((i, v) for i, v in zip(idx, values) if v is not None and i is not None)
        return cls(path, rows)

    @property
    def entities(self) -> list[str]:
        return sorted(self._rows)

    def timelines(self, entity: str) -> list[str]:
        return sorted(self._rows.get(entity, {}))

    def series(self, entity: str, index: str = "tick") -> Series:
        """The entity's rows on ``index`` (raises KeyError naming what exists)."""
        if entity not in self._rows:
            raise KeyError(f"{self.path}: no Scalars entity {entity!r}; have {', '.join(self.entities)}")
        if index not in self._rows[entity]:
            raise KeyError(f"{self.path}: {entity!r} is not on timeline {index!r}; on {self.timelines(entity)}")
        rows = sorted(self._rows[entity][index], key=lambda r: r[0])
        idx = np.array([r[0] for r in rows], dtype=np.int64)
        width = max((len(r[1]) for r in rows), default=0)
        vals = np.full((len(rows), width), np.nan)
        for i, (_, v) in enumerate(rows):
            vals[i, : len(v)] = v
        return Series(idx, vals)

    def index_values(self, entity: str, index: str = "tick") -> np.ndarray:
        return self.series(entity, index).index
