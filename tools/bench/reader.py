"""``mrmc bench reader SESSION.rrd``: what Rerun's own readers and this project's reader recover from damaged copies.

The session is copied intact, truncated at ``--cut`` fractions of its size (default 0.35 and
0.7; each moved into a message's payload by ``tools.logs.reader.mid_message_cut``, as a crash
mid-write leaves it), and with 6 bytes flipped in the middle of every 4th Arrow message of its middle half
(the damage of ``tests/tools/logs/test_walk_log.py``). For each copy it counts the ticks of
``robot/flags`` recovered by:

- ``rrd_reader``: ``rerun.chunk.RrdReader(path).stream()``, chunks taken until it raises;
- ``catalog``: a ``rerun.server.Server`` on loopback serving the file as a dataset, queried
  with ``dataset.reader(index="tick")`` (needs the ``datafusion`` package; skipped without it);
- ``mrmc_rows``: ``tools.logs.reader.read_scalar_tables``: its ``robot/flags`` rows;
- ``mrmc``: ``tools.logs.walk_log.read_walk_log``: intact frames (every walk entity present).

Each reader's wall time is the median of ``--repeats`` reads. This measurement is why
``tools.logs.reader`` reads intact files with ``RrdReader`` and keeps its own framing walker
for damaged ones.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import tempfile
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from tools.logs.reader import message_spans, mid_message_cut

log = logging.getLogger(__name__)

FLAGS = "robot/flags"


def damaged_copies(path: Path, folder: Path, cuts: tuple[float, ...]) -> dict[str, Path]:
    """{"intact", "cut_0.7", ..., "flipped"}: the copies to read."""
    data = path.read_bytes()
    out = {"intact": folder / "intact.rrd"}
    out["intact"].write_bytes(data)
    for c in cuts:
        p = folder / f"cut_{c:g}.rrd"
        p.write_bytes(data[: mid_message_cut(data, int(len(data) * c))])
        out[f"cut_{c:g}"] = p
    arrow = [(start, end) for kind, start, end in message_spans(data) if kind == 2]
    flipped = bytearray(data)
    for start, end in arrow[len(arrow) // 4: 3 * len(arrow) // 4: 4]:
        mid = (start + end) // 2
        flipped[mid:mid + 6] = bytes(b ^ 0xFF for b in flipped[mid:mid + 6])
    out["flipped"] = folder / "flipped.rrd"
    out["flipped"].write_bytes(bytes(flipped))
    return out


def ticks_rrd_reader(path: Path) -> tuple[int, str | None]:
    from rerun.chunk import RrdReader

    ticks: set[int] = set()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for chunk in RrdReader(path).stream():
                if chunk.entity_path.lstrip("/") == FLAGS and not chunk.is_static:
                    batch = chunk.to_record_batch()
                    ticks.update(batch.column(batch.schema.names.index("tick")).to_pylist())
    except (RuntimeError, ValueError, OSError) as exc:
        return len(ticks), str(exc).split(": ", 1)[-1][:120]
    return len(ticks), None


def ticks_catalog(path: Path) -> tuple[int, str | None]:
    import rerun as rr

    try:
        with rr.server.Server(host="127.0.0.1", datasets={"session": [str(path)]}) as server:
            client = server.client()  # kept referenced: the query fails once the client is collected
            dataset = client.get_dataset("session")
            table = dataset.reader(index="tick").to_arrow_table()
    except Exception as exc:  # noqa: BLE001 -- any failure of the reader is the measurement
        return 0, str(exc).splitlines()[0][-120:]
    column = f"/{FLAGS}:Scalars:scalars"
    if column not in table.column_names:
        return 0, f"no {FLAGS} column"
    return int(table.column(column).is_valid().to_numpy(zero_copy_only=False).sum()), None


def ticks_mrmc_rows(path: Path) -> tuple[int, str | None]:
    """The ``robot/flags`` rows this project's reader recovers (comparable with the other readers' counts)."""
    from tools.logs.reader import read_scalar_tables

    try:
        series = read_scalar_tables(path, entities={FLAGS}).series.get(FLAGS, {}).get("tick")
    except ValueError as exc:
        return 0, str(exc)[:120]
    return (0 if series is None else len(series)), None


def ticks_mrmc(path: Path) -> tuple[int, str | None]:
    """The intact walk frames (every walk entity present at the tick) this project's reader recovers."""
    from tools.logs.walk_log import WalkLogError, read_walk_log

    logging.getLogger("tools.logs.walk_log").setLevel(logging.ERROR)  # the warning is expected here
    try:
        return len(read_walk_log(path)), None
    except (WalkLogError, ValueError) as exc:
        return 0, str(exc)[:120]


def run_bench(path: Path, *, cuts: tuple[float, ...] = (0.35, 0.7), repeats: int = 3) -> dict[str, Any]:
    readers = {"rrd_reader": ticks_rrd_reader, "mrmc_rows": ticks_mrmc_rows, "mrmc": ticks_mrmc}
    try:
        import datafusion  # noqa: F401 -- the catalog reader's query engine

        readers["catalog"] = ticks_catalog
    except ImportError:
        log.warning("datafusion is not installed: the catalog reader is skipped (pip install datafusion)")
    result: dict[str, Any] = {"session": str(path), "repeats": repeats, "copies": {}}
    with tempfile.TemporaryDirectory(prefix="mrmc_bench_reader_") as tmp:
        for name, copy in damaged_copies(path, Path(tmp), cuts).items():
            row: dict[str, Any] = {"bytes": copy.stat().st_size}
            for reader, fn in readers.items():
                times, got = [], (0, None)
                for _ in range(repeats):
                    t0 = time.perf_counter()
                    got = fn(copy)
                    times.append(time.perf_counter() - t0)
                row[reader] = {"ticks": got[0], "error": got[1], "wall_s": float(np.median(times))}
            result["copies"][name] = row
    return result


def table_text(result: dict[str, Any]) -> str:
    readers = [k for k in ("rrd_reader", "catalog", "mrmc_rows", "mrmc") if k in next(iter(result["copies"].values()))]
    lines = [f"{'copy':<10}" + "".join(f"{r + ' (s)':>24}" for r in readers)]
    for name, row in result["copies"].items():
        lines.append(f"{name:<10}" + "".join(
            f"{row[r]['ticks']:>12d} ({row[r]['wall_s']:5.2f}){' err' if row[r]['error'] else '    '}" for r in readers))
    return "\n".join(lines)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("session", type=Path, help="an intact session .rrd (e.g. from mrmc demo)")
    parser.add_argument("--cut", type=float, action="append", default=None,
                        help="truncate at this fraction of the size (repeatable; default 0.35 and 0.7)")
    parser.add_argument("--repeats", type=int, default=3, help="reads per reader and copy (median wall time)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def main(args: argparse.Namespace) -> int:
    cuts = tuple(args.cut or (0.35, 0.7))
    if not args.session.is_file() or args.repeats < 1 or not all(0 < c < 1 for c in cuts):
        log.error("need an existing SESSION.rrd, --repeats >= 1 and --cut in (0, 1)")
        return 2
    result = run_bench(args.session, cuts=cuts, repeats=args.repeats)
    print(table_text(result), file=sys.stderr if args.json else sys.stdout)
    if args.json:
        print(json.dumps(result))
    return 0
