"""``mrmc log repair IN.rrd OUT.rrd``: a copy of a truncated or damaged recording that every tool opens.

A daemon killed while it wrote a message leaves that message cut off at the end of the file;
the Rerun viewer then loads nothing ("Data source finished without loading a recording") and
``rerun.chunk.RrdReader`` refuses the whole file. Rerun's own ``rerun rrd merge`` decodes the
stream up to the damage and writes a new file (with its footer) of every whole message before
it: measured on a 20 s demo cut mid-message at 70 %, it kept the same ticks as mrmc's reader.
So a truncated file is repaired by Rerun's tool. It stops at the first damaged message, though,
so a file with damage inside (flipped bytes) keeps more through mrmc's own framing walker
(:func:`tools.logs.reader.repair_rrd`, which drops only the messages that do not decode); the
command uses whichever copy keeps more ticks and says which. An intact file is copied as it is.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

TICK_ENTITY = "robot/flags"  # one row per control tick


def ticks_in(path: Path) -> tuple[int, Any]:
    """(ticks of the per-tick frame, the reader's Recovery) of ``path``."""
    from tools.logs.reader import read_scalar_tables

    tables = read_scalar_tables(path, entities={TICK_ENTITY})
    series = tables.series.get(TICK_ENTITY, {}).get("tick")
    return (0 if series is None else len(series)), tables.recovery


def rerun_merge(src: Path, out: Path) -> str | None:
    """``rerun rrd merge SRC -o OUT`` (the CLI that ships with rerun-sdk); None, or why it failed."""
    cmd = [sys.executable, "-m", "rerun", "rrd", "merge", str(src), "-o", str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    if done.returncode != 0 or not out.exists():
        lines = [line for line in done.stderr.splitlines() if line.strip()]
        return lines[-1] if lines else f"exit {done.returncode}"
    return None


def repair(src: Path, out: Path) -> dict[str, Any]:
    """Write the repaired copy; the figures printed by :func:`main`."""
    from tools.logs.reader import repair_rrd

    kept_before, recovery = ticks_in(src)
    result: dict[str, Any] = {"input": str(src), "output": str(out), "damaged": recovery.damaged,
                              "truncated": recovery.truncated, "problems": recovery.problems,
                              "ticks_readable": kept_before}
    if not recovery.damaged:
        shutil.copyfile(src, out)
        result.update(ticks_kept=kept_before, repaired_by="copy (the file is intact)")
        return result
    with tempfile.TemporaryDirectory(prefix="mrmc-repair-") as tmp:
        merged, walked = Path(tmp) / "merged.rrd", Path(tmp) / "walked.rrd"
        failure = rerun_merge(src, merged)
        merged_ticks = ticks_in(merged)[0] if failure is None else -1
        repair_rrd(src, walked)
        walked_ticks = ticks_in(walked)[0]
        if merged_ticks >= walked_ticks:
            shutil.copyfile(merged, out)
            result.update(ticks_kept=merged_ticks, repaired_by="rerun rrd merge")
        else:
            shutil.copyfile(walked, out)
            why = f"rerun rrd merge failed: {failure}" if failure else f"rerun rrd merge kept {merged_ticks}"
            result.update(ticks_kept=walked_ticks, repaired_by=f"mrmc's framing walker ({why})")
    return result


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = ("Write a copy of a truncated or damaged session .rrd that the viewer and every reader "
                          "opens: every intact tick, through Rerun's own `rerun rrd merge` where that keeps the most.")
    parser.add_argument("input", type=Path, help="the damaged .rrd")
    parser.add_argument("output", type=Path, help="where the repaired copy goes (not the input)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def main(args: argparse.Namespace) -> int:
    from tools.cli import reason
    from tools.logs.reader import NotAnRrdError

    prog = "mrmc log repair"
    if args.output.resolve() == args.input.resolve():
        print(f"{prog}: {args.output}: is the input: write the repaired copy elsewhere", file=sys.stderr)
        return 2
    try:
        result = repair(args.input, args.output)
    except (OSError, NotAnRrdError) as exc:
        print(f"{prog}: {reason(exc)}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(result))
    elif not result["damaged"]:
        print(f"{args.input}: intact ({result['ticks_kept']} ticks); copied to {args.output}")
    else:
        what = "truncated" if result["truncated"] else "damaged"
        print(f"{args.input}: {what} ({'; '.join(result['problems'])})")
        print(f"{args.output}: {result['ticks_kept']} ticks kept, by {result['repaired_by']}; "
              f"open it with: rerun {args.output}")
    return 0
