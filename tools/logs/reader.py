"""Read a daemon's .rrd back: one ``Scalars`` series per entity, indexed by a timeline.

It reads the chunks with ``rerun.chunk.RrdReader`` and needs nothing beyond pyarrow. Rows are
sorted by the chosen index.

    log = RrdLog.load("session.rrd")
    ticks, flags = log.series("robot/flags")            # (n,), (n, 7)
    log.index_values("robot/flags")                      # the tick numbers

Damaged files. Rerun's own readers were measured on damaged copies of a 20 s demo session
(``mrmc bench reader out/demo.rrd``, rerun-sdk 0.41; ticks of ``robot/flags`` recovered of
1000): ``RrdReader`` reads the intact file, yields nothing from a file truncated at 35 % or
70 % and stops at the first damaged message (192 ticks from the flipped-bytes copy); Rerun's
catalog reader (``rerun.server.Server`` + ``dataset.reader``, needs datafusion) recovers a
truncated file (342 / 717 ticks, the same rows as this reader) but fails outright on a
damaged payload (0 ticks). So an intact file is read by ``RrdReader`` as it is, and for a
damaged one this module keeps its own framing walker, which recovers both cases (875
``robot/flags`` rows, 459 intact walk frames, from the flipped copy): :func:`read_chunks` walks the file's framing itself -- a 12-byte file header ("RRF2", version, encoding options), then messages of
``kind (u64 LE), length (u64 LE), payload``, ended by an End message and a 32-byte file
footer -- keeps every complete message, and hands a rebuilt file of those to ``RrdReader``.
A message whose payload does not decode is found by bisection and dropped. What was lost is
reported in a :class:`Recovery` and logged once as a warning naming the file; a file that is
not an .rrd at all raises :class:`NotAnRrdError`.
"""

from __future__ import annotations

import logging
import struct
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tools.logs.rrd_framing import (
    FILE_FOOTER_BYTES,
    FILE_HEADER_BYTES,
    FOURCC,
    KIND_END,
    KIND_STORE_INFO,
    KNOWN_KINDS,
    MESSAGE_HEADER_BYTES,
    rebuilt_rrd,
)

log = logging.getLogger(__name__)

_SCALARS = "Scalars:scalars"
_NAMES = "SeriesLines:names"


class NotAnRrdError(ValueError):
    """The file is not a Rerun .rrd recording (or holds no recording); the message names it."""


@dataclass
class Recovery:
    """What reading a file recovered: messages kept/dropped and why (empty ``problems``: intact)."""

    path: Path
    messages_total: int = 0
    messages_dropped: int = 0
    truncated_bytes: int = 0
    problems: list[str] = field(default_factory=list)
    # (kind, start, end) of the messages that decoded, when the file had to be recovered.
    kept_messages: list[tuple[int, int, int]] = field(default_factory=list)

    @property
    def damaged(self) -> bool:
        return bool(self.problems)

    @property
    def truncated(self) -> bool:
        """The file ends before its last message does (a writer killed mid-write, a short copy)."""
        return self.truncated_bytes > 0

    def note(self, ticks_kept: int, ticks_seen: int | None = None) -> str:
        """One line for whoever reads a damaged file: what is wrong, the ticks kept, how to repair it.

        ``ticks_kept``: the ticks the reader goes on with; ``ticks_seen``: those it found at all
        (more, when the damage cut some entities' rows of the last ticks).
        """
        what = "truncated" if self.truncated else "damaged"
        seen = f" of {ticks_seen} seen" if ticks_seen is not None and ticks_seen != ticks_kept else ""
        dropped = f", {self.messages_dropped} messages dropped" if self.messages_dropped else ""
        return (f"{self.path}: {what} recording ({'; '.join(self.problems)}{dropped}); kept {ticks_kept} "
                f"ticks{seen}; `mrmc log repair {self.path} REPAIRED.rrd` writes a copy the viewer opens")


@dataclass(frozen=True)
class Series:
    """One entity's Scalars over one timeline: ``index`` (n,) and ``values`` (n, k)."""

    index: np.ndarray
    values: np.ndarray

    def __len__(self) -> int:
        return int(self.index.shape[0])


def _scan_messages(data: bytes, recovery: Recovery) -> list[tuple[int, int, int]]:
    """(kind, start, end) of every complete message before the End message or the damage."""
    messages = []
    pos = FILE_HEADER_BYTES
    while pos < len(data):
        if pos + MESSAGE_HEADER_BYTES > len(data):
            recovery.truncated_bytes = len(data) - pos
            recovery.problems.append(f"file ends inside a message header at byte {pos}")
            break
        kind, length = struct.unpack_from("<QQ", data, pos)
        start, end = pos + MESSAGE_HEADER_BYTES, pos + MESSAGE_HEADER_BYTES + length
        if kind not in KNOWN_KINDS:
            # The framing is lost from here on (a damaged header): nothing after it can be trusted.
            recovery.truncated_bytes = len(data) - pos
            recovery.problems.append(f"unknown message kind {kind} at byte {pos}; the rest is unreadable")
            break
        if end > len(data):
            recovery.truncated_bytes = len(data) - pos
            recovery.problems.append(
                f"file truncated: message at byte {pos} needs {length} bytes, {len(data) - start} left")
            break
        if kind == KIND_END:
            # The manifest and a 32-byte file footer follow; the data is complete without them.
            if len(data) - end != FILE_FOOTER_BYTES:
                recovery.problems.append(f"file footer damaged or truncated ({len(data) - end} bytes after "
                                         f"the End message, expected {FILE_FOOTER_BYTES})")
            return messages
        messages.append((kind, start, end))
        pos = end
    return messages


def message_spans(data: bytes) -> list[tuple[int, int, int]]:
    """(kind, payload start, payload end) of every complete message of an .rrd's bytes (kind 2: Arrow data)."""
    return _scan_messages(data, Recovery(Path("<bytes>")))


def mid_message_cut(data: bytes, at: int) -> int:
    """Where to truncate ``data`` near byte ``at`` as a crash mid-write does: ``at`` if it falls strictly
    inside a message's payload, else the middle of the next payload. (``RrdReader`` reads a cut inside a
    16-byte message header, or on a message boundary, as a clean end of file; measured.)"""
    for _kind, start, end in message_spans(data):
        if start < at < end:
            return at
        if at <= start:
            return (start + end + 1) // 2
    raise ValueError(f"no message payload at or after byte {at}")


def _wanted(chunk: Any, entities: set[str] | None) -> bool:
    return entities is None or chunk.is_static or chunk.entity_path.lstrip("/") in entities


def _decode(data: bytes, messages: list[tuple[int, int, int]], tmpdir: Path,
            entities: set[str] | None = None) -> list[Any]:
    """Chunks of a rebuilt file holding the header and ``messages``; raises if one is damaged."""
    from rerun.chunk import RrdReader

    path = tmpdir / "part.rrd"
    path.write_bytes(rebuilt_rrd(data, messages))
    import warnings

    with warnings.catch_warnings():
        # A rebuilt file has no footer; rerun warns about the legacy scan every time.
        warnings.simplefilter("ignore")
        reader = RrdReader(path)
        try:
            stream = reader.stream()
        except ValueError:  # no recording store among these messages
            return []
        return [(chunk, chunk.to_record_batch()) for chunk in stream if _wanted(chunk, entities)]


def _decode_robust(data: bytes, messages: list[tuple[int, int, int]], recovery: Recovery,
                   entities: set[str] | None = None) -> list[Any]:
    """Decode, bisecting to drop messages whose payload does not decode."""
    store_info = [m for m in messages if m[0] == KIND_STORE_INFO]
    recovery.kept_messages.extend(store_info)
    others = [m for m in messages if m[0] != KIND_STORE_INFO]
    with tempfile.TemporaryDirectory(prefix="mrmc_rrd_") as tmp:
        tmpdir = Path(tmp)

        def decode(part: list[tuple[int, int, int]]) -> list[Any]:
            try:
                chunks = _decode(data, store_info + part, tmpdir, entities)
                recovery.kept_messages.extend(part)
                return chunks
            except (RuntimeError, OSError, ValueError) as exc:
                if len(part) <= 1:
                    if part:
                        recovery.messages_dropped += 1
                        reason = str(exc)
                        if reason.startswith("Failed to read RRD file at"):
                            reason = reason.split(": ", 1)[-1]  # drop the temporary file's name
                        recovery.problems.append(f"message at byte {part[0][1]} does not decode: {reason}")
                    return []
                mid = len(part) // 2
                return decode(part[:mid]) + decode(part[mid:])

        # Rerun's decoder can abort the process on some damage: a child tries each message alone
        # first (tools.logs.rrd_probe); only those that decode there are decoded here.
        from tools.logs.rrd_probe import probe_messages

        bad = probe_messages(data, others, store_info)
        for i in sorted(bad):
            recovery.messages_dropped += 1
            recovery.problems.append(f"message at byte {others[i][1]} does not decode: {bad[i]}")
        return decode([m for i, m in enumerate(others) if i not in bad])


def read_chunks(path: str | Path, *, entities: set[str] | None = None) -> tuple[list[tuple[Any, Any]], Recovery]:
    """Every intact chunk of the first recording as ``(chunk, record_batch)``, and what was lost.

    ``entities`` limits the decoded chunks to those entities (static chunks always come).

    Raises:
        NotAnRrdError: the file is not an .rrd (wrong magic, too short) or holds no recording.
        FileNotFoundError: there is no such file.
    """
    path = Path(path)
    data = path.read_bytes()
    recovery = Recovery(path)
    if data[:4] != FOURCC:
        raise NotAnRrdError(f"{path}: not a Rerun .rrd file (it does not begin with {FOURCC.decode()})")
    if len(data) < FILE_HEADER_BYTES:
        raise NotAnRrdError(f"{path}: truncated .rrd: {len(data)} bytes, shorter than the file header")
    messages = _scan_messages(data, recovery)
    recovery.messages_total = len(messages)
    chunks: list[Any] | None = None
    if not recovery.problems:
        # Fast path: an intact file is read as it is.
        try:
            chunks = _read_whole(path, entities)
        except (RuntimeError, ValueError) as exc:
            recovery.problems.append(f"whole-file read failed ({exc}); recovering message by message")
    if chunks is None:
        chunks = _decode_robust(data, messages, recovery, entities)
    if not any(m[0] == KIND_STORE_INFO for m in messages) and not chunks:
        raise NotAnRrdError(f"{path}: no readable recording in this .rrd "
                            f"({'; '.join(recovery.problems) or 'no messages'})")
    return chunks, recovery


def repair_rrd(path: str | Path, out_path: str | Path) -> Recovery:
    """Write a readable copy of a damaged .rrd: its header and every message that decodes, in order.

    For the viewer and other tools that stop at the first damaged message. An intact file is
    copied as it is.
    """
    path, out_path = Path(path), Path(out_path)
    data = path.read_bytes()
    _, recovery = read_chunks(path)
    if not recovery.damaged:
        out_path.write_bytes(data)
        return recovery
    out_path.write_bytes(rebuilt_rrd(data, sorted(set(recovery.kept_messages), key=lambda m: m[1])))
    return recovery


def _read_whole(path: Path, entities: set[str] | None = None) -> list[Any]:
    import warnings

    from rerun.chunk import RrdReader

    with warnings.catch_warnings():
        # An .rrd written without a footer reads fine; rerun's legacy-format warning is noise here.
        warnings.simplefilter("ignore")
        return [(chunk, chunk.to_record_batch()) for chunk in RrdReader(path).stream() if _wanted(chunk, entities)]


def _list_rows(column: Any) -> tuple[np.ndarray, np.ndarray]:
    """A list<double> column as (valid (n,) bool, values (n, k) NaN-padded)."""
    import pyarrow as pa
    import pyarrow.compute as pc

    if isinstance(column, pa.ChunkedArray):
        column = column.combine_chunks()
    n = len(column)
    lengths = np.asarray(pc.list_value_length(column).to_numpy(zero_copy_only=False))
    lengths = np.nan_to_num(lengths.astype(float), nan=0.0).astype(np.int64)  # null rows -> 0
    valid = lengths > 0
    width = int(lengths.max()) if n else 0
    out = np.full((n, width), np.nan)
    if width == 0:
        return valid, out
    flat = np.asarray(pc.list_flatten(column).to_numpy(zero_copy_only=False), dtype=float)
    if np.all(lengths[valid] == width) and flat.size == int(valid.sum()) * width:
        out[valid] = flat.reshape(-1, width)
    else:
        offs = np.concatenate([[0], np.cumsum(lengths)])
        for i in np.flatnonzero(valid):
            out[i, : lengths[i]] = flat[offs[i]:offs[i + 1]]
    return valid, out


@dataclass
class ScalarTables:
    """Every entity's Scalars per timeline as arrays, the static series names, and the recovery."""

    path: Path
    series: dict[str, dict[str, Series]]
    names: dict[str, tuple[str, ...]]
    static: dict[str, dict[str, Any]]
    recovery: Recovery


def read_scalar_tables(path: str | Path, *, entities: set[str] | None = None) -> ScalarTables:
    """Read an .rrd (recovering what a damaged file still holds) into sorted arrays per entity.

    Args:
        path: the .rrd.
        entities: only these entities' Scalars (None: all); static names are always read.
    """
    import pyarrow as pa

    chunks, recovery = read_chunks(path, entities=entities)
    # Per (entity, timeline): the arrow index and value arrays of every chunk, converted once
    # at the end -- per-chunk numpy work costs ~1 ms a chunk, and a session has thousands.
    parts: dict[str, dict[str, tuple[list[Any], list[Any]]]] = {}
    names: dict[str, tuple[str, ...]] = {}
    static: dict[str, dict[str, Any]] = {}
    for chunk, batch in chunks:
        entity = chunk.entity_path.lstrip("/")
        cols = batch.schema.names
        if chunk.is_static:
            if _NAMES in cols:
                rows = batch.column(cols.index(_NAMES)).to_pylist()
                if rows and rows[-1] is not None:
                    names[entity] = tuple(rows[-1])
            for c in cols:
                if c != _NAMES and not c.startswith("rerun."):
                    vals = batch.column(cols.index(c)).to_pylist()
                    if vals and vals[-1] is not None:
                        static.setdefault(entity, {})[c] = vals[-1]
            continue
        if _SCALARS not in cols or (entities is not None and entity not in entities):
            continue
        values = batch.column(cols.index(_SCALARS))
        for timeline in chunk.timeline_names:
            idx, vals = parts.setdefault(entity, {}).setdefault(timeline, ([], []))
            idx.append(batch.column(cols.index(timeline)).cast(pa.int64()))
            vals.append(values)
    series: dict[str, dict[str, Series]] = {}
    for entity, per in parts.items():
        for timeline, (idx_parts, val_parts) in per.items():
            idx_arr = pa.concat_arrays(idx_parts)
            ok_idx = np.asarray(idx_arr.is_valid().to_numpy(zero_copy_only=False), dtype=bool)
            idx = np.asarray(idx_arr.fill_null(0).to_numpy(zero_copy_only=False), dtype=np.int64)
            valid, vals = _list_rows(pa.concat_arrays(val_parts))
            keep = valid & ok_idx
            idx, vals = idx[keep], vals[keep]
            order = np.argsort(idx, kind="stable")
            series.setdefault(entity, {})[timeline] = Series(idx[order], vals[order])
    return ScalarTables(Path(path), series, names, static, recovery)


class RrdLog:
    """The Scalars of every entity of the first recording in an .rrd, per timeline."""

    def __init__(self, path: Path, rows: dict[str, dict[str, Series]],
                 names: dict[str, tuple[str, ...]] | None = None, recovery: Recovery | None = None) -> None:
        self.path = path
        self._rows = rows
        self.names = names or {}
        self.recovery = recovery or Recovery(path)

    @classmethod
    def load(cls, path: str | Path) -> RrdLog:
        tables = read_scalar_tables(path)
        if tables.recovery.damaged:
            ticks = tables.series.get("robot/flags", {}).get("tick")
            log.warning("%s", tables.recovery.note(0 if ticks is None else len(ticks)))
        return cls(tables.path, tables.series, tables.names, tables.recovery)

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
        return self._rows[entity][index]

    def index_values(self, entity: str, index: str = "tick") -> np.ndarray:
        return self.series(entity, index).index
