"""A content-addressed store of job results: a rerun computes only the jobs whose inputs changed.

A job's key is the SHA-256 of everything its result depends on:

- the job function (module and name) and the **code version** of what it runs: the SHA-256 of
  the bytes of every file (sources and data, ``__pycache__`` left out) under the project paths
  the function declares with :func:`cacheable` (e.g. ``robot_side``, ``sim_bridge``), plus the
  Python, NumPy and PyBullet versions. A test runs each declared job in a fresh interpreter and
  checks that every project module it imports lies under its declared paths;
- the job itself, encoded canonically (:func:`canonical_digest`): numbers by their exact value,
  arrays by dtype, shape and bytes, dataclasses and plain objects by class and fields, dicts
  and sets in sorted order. So the world's numbers, the cycle played, the policy (its arrays:
  what its file holds), the seeds and the caps are all in the key. Fields named ``provenance``
  (who made a cycle or a policy, and when) are left out: no episode reads them, and their
  timestamps would make every rerun miss.

An entry is one file ``DIR/<2 hex>/<key>.pkl``: a magic line, the payload's length and SHA-256,
then the pickled result. It is written to a temporary file and renamed, so a reader never sees
half an entry; one that is truncated or damaged anyway (a full disk, a copy cut short) fails its
length or checksum, is removed, counted as ``corrupt`` and recomputed. The store is the user's
own (results are unpickled): point ``--cache`` only at a folder you trust.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import hashlib
import importlib.metadata
import json
import logging
import os
import pickle
import struct
import sys
import tempfile
import threading
import types
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

log = logging.getLogger(__name__)

REPO = Path(__file__).resolve().parents[1]
# Bump when the key's definition or the entry format changes: every old entry then misses.
FORMAT = b"mrmc-result-cache 1\n"
_HEADER = struct.Struct(">Q32s")
# Libraries whose version changes an episode's numbers.
_LIBRARIES = ("numpy", "pybullet", "scipy")
# Field names that describe where a value came from, never what a job computes.
METADATA_FIELDS = frozenset({"provenance"})


@dataclasses.dataclass(frozen=True)
class Cap:
    """A job's time cap that only stops it: a run that ended before the cap is the same run
    under any cap it ended within.

    Attributes:
        field: the job's cap field (seconds).
        ended_s: the time a result ended at before its cap (None: it ran to the cap).
    """

    field: str
    ended_s: Callable[[Any], float | None]


def cacheable(*code_paths: str, cap: Cap | None = None) -> Callable[[Callable[[Any], Any]], Callable[[Any], Any]]:
    """Mark a job function as cacheable; ``code_paths`` (relative to the project root: packages
    or single files) are the code it runs, whose bytes make its code version. With ``cap``, a
    result that ended before its cap is also kept under the job's key without the cap, and
    serves the same job under any cap it ended within (see :meth:`ResultCache.fetch`)."""

    def mark(fn: Callable[[Any], Any]) -> Callable[[Any], Any]:
        fn.cache_code_paths = tuple(code_paths)  # type: ignore[attr-defined]
        fn.cache_cap = cap  # type: ignore[attr-defined]
        return fn

    return mark


def code_paths_of(fn: Callable[[Any], Any]) -> tuple[str, ...] | None:
    """The declared code paths of a job function (None: not cacheable)."""
    return getattr(fn, "cache_code_paths", None)


def _files_under(path: Path) -> list[Path]:
    if path.is_file():
        return [path]
    return sorted(p for p in path.rglob("*") if p.is_file() and "__pycache__" not in p.parts
                  and p.suffix not in (".pyc", ".pyo"))


@functools.lru_cache(maxsize=None)
def code_version(code_paths: tuple[str, ...]) -> str:
    """SHA-256 of the files under ``code_paths`` (relative names and bytes) and the library versions."""
    h = hashlib.sha256()
    for rel in sorted(code_paths):
        path = REPO / rel
        if not path.exists():
            raise FileNotFoundError(f"declared code path {rel!r} is not in {REPO}")
        for f in _files_under(path):
            h.update(str(f.relative_to(REPO)).encode() + b"\0")
            h.update(hashlib.sha256(f.read_bytes()).digest())
    h.update(sys.version.encode())
    for lib in _LIBRARIES:
        try:
            h.update(f"{lib}={importlib.metadata.version(lib)}".encode())
        except importlib.metadata.PackageNotFoundError:
            h.update(f"{lib}=absent".encode())
    return h.hexdigest()


class UnkeyableJob(TypeError):
    """A job holds a value with no canonical encoding (it is then run, never cached)."""


def _feed(h: Any, value: Any) -> None:
    """Write a canonical, type-tagged encoding of ``value`` into the hash ``h``."""
    if value is None or isinstance(value, bool):
        h.update(b"N" if value is None else (b"T" if value else b"F"))
    elif isinstance(value, enum.Enum):
        h.update(b"E" + type(value).__qualname__.encode() + b"\0")
        _feed(h, value.value)
    elif isinstance(value, (int, np.integer)):
        h.update(b"i" + str(int(value)).encode() + b"\0")
    elif isinstance(value, (float, np.floating)):
        h.update(b"f" + float(value).hex().encode() + b"\0")
    elif isinstance(value, str):
        data = value.encode()
        h.update(b"s" + struct.pack(">Q", len(data)) + data)
    elif isinstance(value, (bytes, bytearray)):
        h.update(b"b" + struct.pack(">Q", len(value)) + bytes(value))
    elif isinstance(value, Path):
        h.update(b"p")
        _feed(h, str(value))
    elif isinstance(value, np.ndarray):
        if value.dtype.hasobject:
            h.update(b"O" + struct.pack(">Q", value.size))
            _feed(h, value.shape)
            for item in value.ravel():
                _feed(h, item)
        else:
            h.update(b"a" + value.dtype.str.encode() + b"\0")
            _feed(h, value.shape)
            h.update(np.ascontiguousarray(value).tobytes())
    elif isinstance(value, (tuple, list)):
        h.update((b"t" if isinstance(value, tuple) else b"l") + struct.pack(">Q", len(value)))
        for item in value:
            _feed(h, item)
    elif isinstance(value, dict):
        items = sorted((canonical_digest(k), k, v) for k, v in ((k, value[k]) for k in value))
        h.update(b"d" + struct.pack(">Q", len(items)))
        for kd, _, v in items:
            h.update(kd)
            _feed(h, v)
    elif isinstance(value, (set, frozenset)):
        h.update(b"S" + struct.pack(">Q", len(value)))
        for d in sorted(canonical_digest(v) for v in value):
            h.update(d)
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        _feed_object(h, value, {f.name: getattr(value, f.name) for f in dataclasses.fields(value)})
    elif isinstance(value, type) or isinstance(value, (types.FunctionType, types.BuiltinFunctionType)):
        # A class or a module-level function, by name; a closure or lambda has no stable name.
        if "<" in value.__qualname__:
            raise UnkeyableJob(f"a local function or lambda ({value.__qualname__})")
        h.update(b"c" + f"{value.__module__}.{value.__qualname__}".encode() + b"\0")
    elif isinstance(value, types.MethodType):
        raise UnkeyableJob(f"a bound method ({value.__qualname__})")
    elif hasattr(value, "__dict__") or hasattr(type(value), "__slots__"):
        fields = dict(getattr(value, "__dict__", {}))
        for name in getattr(type(value), "__slots__", ()):
            if hasattr(value, name):
                fields[name] = getattr(value, name)
        _feed_object(h, value, fields)
    else:
        raise UnkeyableJob(f"no canonical encoding for a {type(value).__qualname__}")


def _feed_object(h: Any, value: Any, fields: dict[str, Any]) -> None:
    cls = type(value)
    h.update(b"o" + f"{cls.__module__}.{cls.__qualname__}".encode() + b"\0")
    _feed(h, {k: v for k, v in fields.items() if k not in METADATA_FIELDS})


def canonical_digest(value: Any) -> bytes:
    """The SHA-256 of ``value``'s canonical encoding (equal values, equal digests, in any process)."""
    h = hashlib.sha256()
    _feed(h, value)
    return h.digest()


def job_key(fn: Callable[[Any], Any], job: Any) -> str | None:
    """The cache key of ``fn(job)`` (hex), or None when ``fn`` is not cacheable or ``job`` not keyable."""
    paths = code_paths_of(fn)
    if paths is None:
        return None
    h = hashlib.sha256(FORMAT)
    h.update(f"{fn.__module__}.{fn.__qualname__}\0".encode())
    h.update(code_version(paths).encode())
    try:
        h.update(canonical_digest(job))
    except UnkeyableJob as exc:
        log.warning("not cached: %s(%s): %s", fn.__qualname__, type(job).__qualname__, exc)
        return None
    return h.hexdigest()


@dataclasses.dataclass(frozen=True)
class Lookup:
    """Where a job's result is kept: its key, and (a job with a :class:`Cap`) its key without the cap."""

    key: str
    uncapped: str | None = None


class ResultCache:
    """Results by key under ``root``; counts hits, misses and corrupt entries per job function."""

    def __init__(self, root: Path | str) -> None:
        self.root = Path(root)
        self.hits: Counter[str] = Counter()
        self.misses: Counter[str] = Counter()
        self.corrupt = 0
        self._lock = threading.Lock()

    def fetch(self, fn: Callable[[Any], Any], job: Any) -> tuple[Lookup | None, bool, Any]:
        """(where the result is kept, found, result) of ``fn(job)``; (None, False, None) when not cacheable.

        A job with a :class:`Cap` whose exact entry is missing is served by the entry kept without
        its cap when that run ended (by a fall, say) within this job's cap: its trajectory never
        met a cap, so any cap it ended within gives the same result. A test checks this of the
        walk episodes.
        """
        key = job_key(fn, job)
        if key is None:
            return None, False, None
        cap: Cap | None = getattr(fn, "cache_cap", None)
        where = Lookup(key, None if cap is None else job_key(fn, dataclasses.replace(job, **{cap.field: None})))
        found, value = self.get(key, kind=fn.__name__, count=where.uncapped is None)
        if not found and where.uncapped is not None:
            found, value = self.get(where.uncapped, kind=fn.__name__, count=False)
            ended = cap.ended_s(value) if found else None
            found = found and ended is not None and ended <= float(getattr(job, cap.field)) + 1e-6
            self._count(self.hits if found else self.misses, fn.__name__)
            value = value if found else None
        elif where.uncapped is not None:
            self._count(self.hits, fn.__name__)
        return where, found, value

    def store(self, where: Lookup, fn: Callable[[Any], Any], result: Any) -> None:
        """Keep ``result`` where :meth:`fetch` looks for it (without the cap too when it ended before it)."""
        self.put(where.key, result)
        cap: Cap | None = getattr(fn, "cache_cap", None)
        if where.uncapped is not None and cap is not None and cap.ended_s(result) is not None:
            self.put(where.uncapped, result)

    def _path(self, key: str) -> Path:
        return self.root / key[:2] / f"{key}.pkl"

    def get(self, key: str, *, kind: str = "job", count: bool = True) -> tuple[bool, Any]:
        """(True, result) for a sound entry, else (False, None); a damaged entry is removed.
        ``count``: count the hit or miss under ``kind``."""
        path = self._path(key)
        try:
            data = path.read_bytes()
        except FileNotFoundError:
            if count:
                self._count(self.misses, kind)
            return False, None
        value = self._decode(data, path)
        if value is _DAMAGED:
            with self._lock:
                self.corrupt += 1
            path.unlink(missing_ok=True)
            if count:
                self._count(self.misses, kind)
            return False, None
        if count:
            self._count(self.hits, kind)
        return True, value

    def put(self, key: str, result: Any) -> None:
        """Store ``result`` under ``key`` (atomically: a temporary file renamed into place)."""
        payload = pickle.dumps(result, protocol=pickle.HIGHEST_PROTOCOL)
        path = self._path(key)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".partial-", suffix=".pkl")
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(FORMAT + _HEADER.pack(len(payload), hashlib.sha256(payload).digest()) + payload)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise

    @staticmethod
    def _decode(data: bytes, path: Path) -> Any:
        head = len(FORMAT) + _HEADER.size
        if len(data) < head or not data.startswith(FORMAT):
            log.warning("cache entry %s is damaged (no header): recomputed", path.name)
            return _DAMAGED
        length, digest = _HEADER.unpack_from(data, len(FORMAT))
        payload = data[head:]
        if len(payload) != length or hashlib.sha256(payload).digest() != digest:
            log.warning("cache entry %s is damaged (%d of %d bytes, checksum %s): recomputed", path.name,
                        len(payload), length, "bad" if len(payload) == length else "not checked")
            return _DAMAGED
        try:
            return pickle.loads(payload)
        except Exception as exc:  # a sound checksum over a payload this code cannot read
            log.warning("cache entry %s cannot be read (%s): recomputed", path.name, exc)
            return _DAMAGED

    def _count(self, counter: Counter[str], kind: str) -> None:
        with self._lock:
            counter[kind] += 1

    def summary(self) -> dict[str, Any]:
        """Hits and misses per job function, their totals, the share served, the damaged entries."""
        kinds = sorted(set(self.hits) | set(self.misses))
        hits, misses = sum(self.hits.values()), sum(self.misses.values())
        return {"dir": str(self.root), "hits": hits, "misses": misses,
                "served_share": hits / (hits + misses) if hits + misses else 0.0, "corrupt": self.corrupt,
                "by_job": {k: {"hits": self.hits[k], "misses": self.misses[k]} for k in kinds}}

    def summary_line(self) -> str:
        s = self.summary()
        parts = ", ".join(f"{k} {v['hits']}/{v['hits'] + v['misses']}" for k, v in s["by_job"].items())
        return (f"cache {s['dir']}: {s['hits']} of {s['hits'] + s['misses']} jobs served from the cache "
                f"({s['served_share']:.0%}; {parts})" + (f", {s['corrupt']} damaged entries recomputed"
                                                          if s["corrupt"] else ""))

    def write_use(self, out: Path | str) -> None:
        """Log :meth:`summary_line` and keep the summary as ``OUT/cache_use.json``."""
        log.info("%s", self.summary_line())
        Path(out).mkdir(parents=True, exist_ok=True)
        (Path(out) / "cache_use.json").write_text(json.dumps(self.summary(), indent=1))


_DAMAGED = object()


def default_cache_dir(out: Path | str) -> Path:
    """Where ``--cache`` points by default: ``OUT/cache``, next to the results it made."""
    return Path(out) / "cache"


def add_cache_arguments(parser: Any) -> None:
    """``--cache DIR`` and ``--no-cache``, the same on every experiment command that caches."""
    parser.add_argument("--cache", default=None, metavar="DIR",
                        help="keep every job's result here and reuse those whose inputs and code are unchanged "
                             "(default: OUT/cache)")
    parser.add_argument("--no-cache", action="store_true",
                        help="run every job, read and write no cache")


def cache_from_args(args: Any, out: Path | str) -> ResultCache | None:
    """The cache the parsed options name (None with ``--no-cache``); ValueError for both at once."""
    if args.no_cache:
        if args.cache is not None:
            raise ValueError("--cache and --no-cache: choose one")
        return None
    return ResultCache(args.cache if args.cache is not None else default_cache_dir(out))
