"""The demonstration database D (thesis 3.3, 3.5.4, 3.5.6): append-only, persisted, stamped.

Every record is one demonstration: the state at its resolution, the teacher's action, and
stamps: the session's monotonic time ``t_ns`` and ``tick``, the ``resolution`` index, the
``kind`` (``correct``: a substitute/corrective action at that resolution; ``elaborate``: go
to the next finer resolution, stored with the state in the finest representation), and the
``session`` id it came from.

File format (one file, little-endian)::

    header:  b"MRMCDEMO" | u32 version (=1) | u32 n | n bytes of UTF-8 JSON
             {"format": "mrmc.demonstrations", "version": 1, "created_utc": ..., "meta": {...}}
    record:  u32 payload_len | u32 crc32(payload) | payload
    payload: i64 t_ns | i64 tick | u16 resolution | u8 kind | u16 n_state | u16 n_action |
             u16 n_session | f64[n_state] state | f64[n_action] action | n_session bytes UTF-8

Appending only ever writes after the last intact record; nothing already recorded is
rewritten. A torn last record (the writer died mid-write) is detected by its length or CRC,
skipped with a warning on load, and cut off when the file is next opened for appending (it
never was a record). A damaged record *inside* the file stops the read there with a warning;
opening such a file for appending is refused rather than risk burying later records.
"""

from __future__ import annotations

import datetime as _dt
import json
import logging
import struct
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

# A demonstration's kinds are a teacher's words (the task wire names them).
from robot_side.link.task_wire import CORRECT, ELABORATE

log = logging.getLogger(__name__)

DEMO_FORMAT = "mrmc.demonstrations"
DEMO_VERSION = 1
MAGIC = b"MRMCDEMO"

KINDS: tuple[str, ...] = (CORRECT, ELABORATE)
_KIND_CODE = {k: i for i, k in enumerate(KINDS)}

_PREFIX = struct.Struct("<II")  # payload_len, crc32
_FIXED = struct.Struct("<qqHBHHH")  # t_ns, tick, resolution, kind, n_state, n_action, n_session
_MAX_PAYLOAD = 1 << 24


class DemonstrationFileError(ValueError):
    """A demonstration file that cannot be used; the message names the file and the problem."""


@dataclass(frozen=True)
class DemonstrationSet:
    """Demonstrations of one shape as arrays (what a generaliser fits on).

    Attributes:
        t_ns: (N,) the session's monotonic time of each demonstration.
        tick: (N,) the control tick (-1 where unknown).
        resolution: (N,) resolution index.
        kind: (N,) ``"correct"`` or ``"elaborate"``.
        states: (N, D) states at their resolution.
        actions: (N, A) actions (A may be 0 for elaborate commands).
        session: (N,) session ids.
    """

    t_ns: np.ndarray
    tick: np.ndarray
    resolution: np.ndarray
    kind: np.ndarray
    states: np.ndarray
    actions: np.ndarray
    session: np.ndarray

    def __len__(self) -> int:
        return int(self.t_ns.shape[0])


@dataclass(frozen=True)
class _Record:
    t_ns: int
    tick: int
    resolution: int
    kind: str
    state: np.ndarray
    action: np.ndarray
    session: str


def _encode(rec: _Record) -> bytes:
    session = rec.session.encode()
    payload = b"".join((
        _FIXED.pack(rec.t_ns, rec.tick, rec.resolution, _KIND_CODE[rec.kind], rec.state.size, rec.action.size, len(session)),
        rec.state.astype("<f8").tobytes(), rec.action.astype("<f8").tobytes(), session,
    ))
    return _PREFIX.pack(len(payload), zlib.crc32(payload)) + payload


def _decode(payload: bytes) -> _Record:
    t_ns, tick, res, kind, ns, na, nsess = _FIXED.unpack_from(payload, 0)
    off = _FIXED.size
    if off + 8 * (ns + na) + nsess != len(payload) or kind >= len(KINDS):
        raise ValueError("record fields do not match its length")
    state = np.frombuffer(payload, dtype="<f8", count=ns, offset=off).astype(float)
    off += 8 * ns
    action = np.frombuffer(payload, dtype="<f8", count=na, offset=off).astype(float)
    off += 8 * na
    return _Record(t_ns, tick, res, KINDS[kind], state, action, payload[off:].decode())


def _read_file(path: Path) -> tuple[dict[str, Any], list[_Record], int, str | None]:
    """(header, intact records, byte offset after the last intact record, problem or None)."""
    data = path.read_bytes()
    if len(data) < len(MAGIC) + 8 or data[: len(MAGIC)] != MAGIC:
        raise DemonstrationFileError(f"{path}: not a demonstration database (bad magic)")
    version, n = struct.unpack_from("<II", data, len(MAGIC))
    if version != DEMO_VERSION:
        raise DemonstrationFileError(f"{path}: version {version} is not {DEMO_VERSION}")
    off = len(MAGIC) + 8
    try:
        header = json.loads(data[off: off + n].decode())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DemonstrationFileError(f"{path}: header is not JSON ({exc})") from exc
    off += n
    records: list[_Record] = []
    problem = None
    while off < len(data):
        if len(data) - off < _PREFIX.size:
            problem = f"torn last record: {len(data) - off} bytes at offset {off} skipped"
            break
        length, crc = _PREFIX.unpack_from(data, off)
        end = off + _PREFIX.size + length
        if length > _MAX_PAYLOAD or end > len(data):
            problem = f"torn last record: {len(data) - off} bytes at offset {off} skipped"
            break
        payload = data[off + _PREFIX.size: end]
        try:
            if zlib.crc32(payload) != crc:
                raise ValueError("CRC mismatch")
            records.append(_decode(payload))
        except (ValueError, struct.error, UnicodeDecodeError) as exc:
            where = "last record" if end == len(data) else "record inside the file"
            problem = f"damaged {where} at offset {off} ({exc}); {len(data) - off} bytes not read"
            break
        off = end
    return header, records, off, problem


class DemonstrationDatabase:
    """An open demonstration database: all its records in memory, new ones appended on disk.

    Use as a context manager (the file is closed in ``finally``)::

        with DemonstrationDatabase(path, meta={"domain": "walk"}) as db:
            db.append(state=s, action=c, resolution=0, kind=CORRECT, session="s1", t_ns=t, tick=k)
            demos = db.query(resolution=0, kind=CORRECT)

    Args:
        path: the database file; created (with ``meta`` in its header) if missing.
        meta: JSON-able header record for a new file (e.g. the state and action names per
            resolution); ignored for an existing file, whose header is ``self.header``.
        readonly: open without appending (no file handle, nothing is cut off).
    """

    def __init__(self, path: str | Path, *, meta: Mapping[str, Any] | None = None, readonly: bool = False) -> None:
        self.path = Path(path)
        self.readonly = readonly
        self._fh = None
        self.warning: str | None = None
        if self.path.exists():
            self.header, self._records, end, problem = _read_file(self.path)
            if problem is not None:
                self.warning = f"{self.path}: {problem}"
                log.warning("%s", self.warning)
                if not readonly:
                    if not problem.startswith("torn last record") and "damaged last record" not in problem:
                        raise DemonstrationFileError(f"{self.path}: will not append after a damaged record ({problem})")
                    # Only the torn tail goes: it never was a record.
                    with self.path.open("r+b") as fh:
                        fh.truncate(end)
        else:
            if readonly:
                raise DemonstrationFileError(f"{self.path}: no such demonstration database")
            self.header = {
                "format": DEMO_FORMAT, "version": DEMO_VERSION,
                "created_utc": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
                "meta": dict(meta or {}),
            }
            head = json.dumps(self.header).encode()
            with self.path.open("xb") as fh:
                fh.write(MAGIC + struct.pack("<II", DEMO_VERSION, len(head)) + head)
            self._records = []
        if not readonly:
            self._fh = self.path.open("ab")

    @classmethod
    def load(cls, path: str | Path) -> DemonstrationDatabase:
        """Open read-only (intact records; a damaged tail is reported in ``warning``)."""
        return cls(path, readonly=True)

    def __enter__(self) -> DemonstrationDatabase:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self._fh is not None:
            try:
                self._fh.flush()
            finally:
                self._fh.close()
                self._fh = None

    def __len__(self) -> int:
        return len(self._records)

    @property
    def meta(self) -> dict[str, Any]:
        return dict(self.header.get("meta", {}))

    def append(self, *, state: Sequence[float] | np.ndarray, action: Sequence[float] | np.ndarray | None,
               resolution: int = 0, kind: str = CORRECT, session: str = "", t_ns: int = 0, tick: int = -1) -> None:
        """Append one demonstration and flush it to the OS."""
        self.append_many(
            np.asarray(state, dtype=float)[None, :],
            np.zeros((1, 0)) if action is None else np.asarray(action, dtype=float)[None, :],
            resolution=resolution, kind=kind, session=session, t_ns=[t_ns], tick=[tick],
        )

    def append_many(self, states: np.ndarray, actions: np.ndarray, *, resolution: int = 0, kind: str = CORRECT,
                    session: str = "", t_ns: Sequence[int] | np.ndarray | None = None,
                    tick: Sequence[int] | np.ndarray | None = None) -> None:
        """Append N demonstrations of one resolution, kind and session in one write."""
        if self._fh is None:
            raise DemonstrationFileError(f"{self.path}: opened read-only or closed")
        if kind not in _KIND_CODE:
            raise ValueError(f"kind {kind!r} is not one of {KINDS}")
        if not 0 <= int(resolution) < 65536:
            raise ValueError(f"resolution {resolution} is not in 0..65535")
        s = np.asarray(states, dtype=float)
        a = np.asarray(actions, dtype=float)
        if s.ndim != 2 or a.ndim != 2 or s.shape[0] != a.shape[0]:
            raise ValueError(f"states {s.shape} and actions {a.shape} must be (N, D) and (N, A)")
        if not (np.all(np.isfinite(s)) and np.all(np.isfinite(a))):
            raise ValueError("demonstrations must be finite")
        n = s.shape[0]
        ts = np.zeros(n, dtype=np.int64) if t_ns is None else np.asarray(t_ns, dtype=np.int64)
        ks = np.full(n, -1, dtype=np.int64) if tick is None else np.asarray(tick, dtype=np.int64)
        if ts.shape != (n,) or ks.shape != (n,):
            raise ValueError(f"t_ns and tick must be ({n},)")
        recs = [_Record(int(ts[i]), int(ks[i]), int(resolution), kind, s[i].copy(), a[i].copy(), str(session))
                for i in range(n)]
        self._fh.write(b"".join(_encode(r) for r in recs))
        self._fh.flush()
        self._records.extend(recs)

    def query(self, *, resolution: int | None = None, kind: str | None = None,
              session: str | None = None) -> DemonstrationSet:
        """The matching demonstrations as arrays (all must share state and action widths)."""
        recs = [r for r in self._records
                if (resolution is None or r.resolution == resolution)
                and (kind is None or r.kind == kind) and (session is None or r.session == session)]
        widths = {(r.state.size, r.action.size) for r in recs}
        if len(widths) > 1:
            raise ValueError(f"{self.path}: matching demonstrations have different (state, action) widths "
                             f"{sorted(widths)}; query one resolution")
        ds, da = widths.pop() if widths else (0, 0)
        return DemonstrationSet(
            t_ns=np.array([r.t_ns for r in recs], dtype=np.int64),
            tick=np.array([r.tick for r in recs], dtype=np.int64),
            resolution=np.array([r.resolution for r in recs], dtype=np.int64),
            kind=np.array([r.kind for r in recs], dtype=object),
            states=np.array([r.state for r in recs]).reshape(len(recs), ds),
            actions=np.array([r.action for r in recs]).reshape(len(recs), da),
            session=np.array([r.session for r in recs], dtype=object),
        )

    def resolutions(self) -> list[int]:
        return sorted({r.resolution for r in self._records})

    def sessions(self) -> list[str]:
        return sorted({r.session for r in self._records})
