"""Which messages of a damaged .rrd decode, tried one by one in a child process.

Some damage makes Rerun's native decoder abort the whole process (seen in CI: a flipped
payload inside ``LazyChunkStream``), which no ``except`` can catch. So the recovery of a
damaged file (:mod:`tools.logs.reader`) first asks a child: it decodes each message alone
(with the file header and the store info) and prints one line per message, ``<i> ok`` or
``<i> bad <reason>``. When the child dies mid-message, that message is the culprit: it is
marked bad ("the decoder aborted") and a new child goes on after it.

Run as ``python -m tools.logs.rrd_probe DATA.rrd MESSAGES.json START`` (internal).
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

def probe_messages(data: bytes, messages: list[tuple[int, int, int]],
                   store_info: list[tuple[int, int, int]]) -> dict[int, str]:
    """Index -> reason of every message in ``messages`` that does not decode alone (or aborts the decoder)."""
    bad: dict[int, str] = {}
    with tempfile.TemporaryDirectory(prefix="mrmc_rrd_probe_") as tmp:
        src, spec = Path(tmp) / "src.rrd", Path(tmp) / "messages.json"
        src.write_bytes(data)
        spec.write_text(json.dumps({"messages": messages, "store_info": store_info}))
        start = 0
        while start < len(messages):
            proc = subprocess.Popen([sys.executable, "-m", "tools.logs.rrd_probe", str(src), str(spec), str(start)],
                                    stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                                    cwd=Path(__file__).resolve().parents[2])
            last = start - 1
            assert proc.stdout is not None
            for line in proc.stdout:
                index, verdict, *reason = line.rstrip("\n").split(" ", 2)
                last = int(index)
                if verdict != "ok":
                    bad[last] = reason[0] if reason else "does not decode"
            rc = proc.wait()
            if last + 1 >= len(messages):
                break
            # The child died on message last + 1.
            bad[last + 1] = f"the decoder aborted on it (exit {rc})"
            start = last + 2
    return bad


def _probe(src: Path, spec: Path, start: int) -> None:
    from rerun.chunk import RrdReader

    from tools.logs.rrd_framing import rebuilt_rrd

    data = src.read_bytes()
    d = json.loads(spec.read_text())
    messages = [tuple(m) for m in d["messages"]]
    store_info = [tuple(m) for m in d["store_info"]]
    with tempfile.TemporaryDirectory(prefix="mrmc_rrd_part_") as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a rebuilt file has no footer: rerun warns every time
        part = Path(tmp) / "part.rrd"
        for i in range(start, len(messages)):
            part.write_bytes(rebuilt_rrd(data, store_info + [messages[i]]))
            try:
                try:
                    stream = RrdReader(part).stream()
                except ValueError:  # no recording store among these bytes: nothing to decode, no damage
                    stream = []
                for chunk in stream:
                    chunk.to_record_batch()
                verdict = "ok"
            except (RuntimeError, OSError, ValueError) as exc:
                reason = str(exc)
                if reason.startswith("Failed to read RRD file at"):
                    reason = reason.split(": ", 1)[-1]  # drop the temporary file's name
                verdict = f"bad {reason}".replace("\n", " ")
            print(f"{i} {verdict}", flush=True)


if __name__ == "__main__":
    _probe(Path(sys.argv[1]), Path(sys.argv[2]), int(sys.argv[3]))
