"""Reading the project's ``.npz`` records (policies, walk cycles, session logs) without pickle.

Each record is a numpy ``.npz`` archive of plain numeric arrays plus a ``meta`` array that
holds UTF-8 JSON. Loading never unpickles: a pickled object can run code when it is read, so
a file that holds one is refused, and the reason says so in plain words (numpy's own message
suggests loading it "unsafely", which is the wrong advice for a file someone handed you).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

_ZIP_MAGIC = b"PK\x03\x04"
_EMPTY_ZIP_MAGIC = b"PK\x05\x06"
_PICKLE_PROTOCOL_MARK = 0x80


class NpzRecordError(ValueError):
    """A file that is not a readable record; the message is the reason only (the caller adds the path)."""


def _sniff(path: Path) -> None:
    try:
        with path.open("rb") as fh:
            head = fh.read(4)
    except FileNotFoundError as exc:
        raise NpzRecordError("no such file") from exc
    except IsADirectoryError as exc:
        raise NpzRecordError("is a directory, not a file") from exc
    except OSError as exc:
        raise NpzRecordError(f"cannot be read ({exc.strerror or exc})") from exc
    if head in (_ZIP_MAGIC, _EMPTY_ZIP_MAGIC):
        return
    if head[:1] and head[0] == _PICKLE_PROTOCOL_MARK:
        raise NpzRecordError("it is a Python pickle, which mrmc never loads (unpickling can run code)")
    if not head:
        raise NpzRecordError("the file is empty")
    raise NpzRecordError("it is not an .npz archive")


def read_npz_record(path: str | Path, *, required: tuple[str, ...] = ()) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """(meta, arrays) of an ``.npz`` record: ``meta`` decoded from JSON, every other array copied out.

    Raises:
        NpzRecordError: the file is missing, not an ``.npz`` archive, holds pickled objects,
            lacks the ``meta`` record or one of ``required``, or its meta is not a JSON object.
    """
    path = Path(path)
    _sniff(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            missing = [name for name in ("meta", *required) if name not in data.files]
            if missing:
                raise NpzRecordError(f"it has no {missing[0]!r} record")
            meta_array = data["meta"]
            if meta_array.dtype != np.uint8:
                raise NpzRecordError(f"its 'meta' record is {meta_array.dtype} values, not JSON bytes")
            meta_bytes = meta_array.tobytes()
            arrays = {k: np.array(data[k]) for k in data.files if k != "meta"}
    except NpzRecordError:
        raise
    except ValueError as exc:
        if "allow_pickle" in str(exc) or "pickled" in str(exc):
            raise NpzRecordError("it holds Python objects (pickled), which mrmc never loads") from exc
        raise NpzRecordError(f"it is a damaged .npz archive ({exc})") from exc
    except (OSError, EOFError, TypeError) as exc:
        raise NpzRecordError(f"it is a damaged .npz archive ({exc})") from exc
    try:
        meta = json.loads(meta_bytes.decode())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise NpzRecordError("its 'meta' record is not JSON") from exc
    if not isinstance(meta, dict):
        raise NpzRecordError(f"its 'meta' record is a JSON {type(meta).__name__}, not an object")
    return meta, arrays
