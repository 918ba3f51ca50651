"""Fixed-seed behaviour fingerprints: prove a refactor changed nothing.

``python -m tools.bench.behaviour_check record --out F.json [--repo DIR]`` runs a fixed set of
seeded commands (walk episodes, the small experiments, a 20 s demo) from the checkout DIR
(default: this one), keeps their JSON output without wall-clock figures and paths, and
writes one file. ``compare A.json B.json`` says, per command, whether two such files are
bit-identical (floats compared by their JSON text) and lists the first differences.

The demo runs a live teacher over Zenoh, so part of its output depends on timing: it is
recorded twice and only the entries equal in both runs are kept (the others are listed
under ``timing_dependent``). Everything else is seeded and must repeat exactly.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[2]

# Keys that carry wall-clock time, machine paths or provenance, never behaviour.
_VOLATILE_KEY = re.compile(r"(_ms$|_ms_|_us$|_us_|^cost_us|^cost_s$|^cost_share$|wall|elapsed|duration|timing|^rrd$|^out$|path|^commit$|git|^files$|"
                           r"plot|^started|^finished|^host|^workers$|^cluster$|^progress|^version$)")


@dataclass(frozen=True)
class Check:
    """One seeded command whose JSON is part of the fingerprint."""

    name: str
    argv: tuple[str, ...]
    uses_out: bool = False          # the command takes ``--out DIR``
    walk_world: bool = False        # the walk world's level can be named (``--uncertainty``)
    repeats: int = 1                # >1: keep only what repeats (timing-dependent output)


CHECKS: tuple[Check, ...] = (
    Check("walk_run_openloop", ("walk", "run", "--controller", "openloop", "--runs", "3", "--seed", "0",
                                "--max-seconds", "30", "--json"), walk_world=True),
    Check("walk_run_engine", ("walk", "run", "--controller", "engine", "--runs", "3", "--seed", "0",
                              "--max-seconds", "15", "--json"), walk_world=True),
    Check("experiment_walk", ("experiment", "walk", "--runs", "2", "--max-seconds", "10", "--train-minutes", "0.5",
                              "--advice-seeds", "1", "--advice-seconds", "5", "--session-seconds", "10",
                              "--workers", "1", "--json"), uses_out=True, walk_world=True),
    Check("experiment_obstacle", ("experiment", "obstacle", "--trials", "4", "--no-plots", "--json"), uses_out=True),
    Check("experiment_dribble", ("experiment", "dribble", "--trials", "2", "--train-trials", "1", "--seed", "3",
                                 "--json"), uses_out=True),
    Check("experiment_teacher", ("experiment", "teacher", "--runs", "3", "--seed", "500", "--max-seconds", "10",
                                 "--json"), uses_out=True, walk_world=True),
    Check("demo", ("demo", "--seconds", "20", "--json"), uses_out=True, repeats=2),
)


def _clean(value: Any, out_dir: str, repo: str = "") -> Any:
    """The behaviour part of a JSON value: volatile keys dropped, the output folder and the checkout neutralised."""
    if isinstance(value, dict):
        return {k: _clean(v, out_dir, repo) for k, v in value.items() if not _VOLATILE_KEY.search(str(k))}
    if isinstance(value, list):
        return [_clean(v, out_dir, repo) for v in value]
    if isinstance(value, str):
        if out_dir and out_dir in value:
            value = value.replace(out_dir, "<out>")
        if repo and repo in value:
            value = value.replace(repo, "<repo>")
    return value


def _common(a: Any, b: Any) -> tuple[Any, list[str]]:
    """What two runs agree on, and the paths where they differ."""
    if isinstance(a, dict) and isinstance(b, dict) and set(a) == set(b):
        kept, varying = {}, []
        for k in a:
            sub, v = _common(a[k], b[k])
            varying += [f"{k}.{p}" if p else k for p in v]
            if not v or sub is not None:
                kept[k] = sub
        return kept, varying
    if json.dumps(a) == json.dumps(b):
        return a, []
    return None, [""]


def _run_once(check: Check, repo: Path, walk_uncertainty: str | None) -> Any:
    with tempfile.TemporaryDirectory(prefix=f"mrmc-{check.name}-") as tmp:
        argv = list(check.argv)
        if check.uses_out:
            argv += ["--out", tmp]
        if check.walk_world and walk_uncertainty:
            argv += ["--uncertainty", walk_uncertainty]
        env = dict(os.environ, PYTHONPATH=str(repo), SDL_VIDEODRIVER="dummy")
        proc = subprocess.run([sys.executable, "-m", "tools.cli", *argv], cwd=repo, env=env,
                              capture_output=True, text=True, timeout=3600)
        if proc.returncode != 0:
            raise RuntimeError(f"{check.name}: `mrmc {' '.join(argv)}` exited {proc.returncode}: "
                               f"{proc.stderr.strip().splitlines()[-1:] or ''}")
        return _clean(json.loads(proc.stdout), tmp, str(repo))


def record(repo: Path, walk_uncertainty: str | None, only: set[str] | None, out: Path,
           update: bool = False) -> dict[str, Any]:
    """Run the chosen checks, writing ``out`` after each (a failed check is kept as its error).

    With ``update`` the checks already in ``out`` that are not run again are kept.
    """
    result: dict[str, Any] = {"repo": str(repo), "commit": _commit(repo), "checks": {}}
    if update and out.exists():
        previous = json.loads(out.read_text())
        result["checks"] = previous.get("checks", {})
        result["commits"] = sorted(set(previous.get("commits", [previous.get("commit")])) | {result["commit"]})
    chosen = [c for c in CHECKS if only is None or c.name in only]
    for i, check in enumerate(chosen, 1):
        t0 = time.monotonic()
        try:
            runs = [_run_once(check, repo, walk_uncertainty) for _ in range(check.repeats)]
        except (RuntimeError, subprocess.TimeoutExpired, json.JSONDecodeError) as exc:
            result["checks"][check.name] = {"error": str(exc)}
            print(f"[{i}/{len(chosen)}] {check.name}: FAILED: {exc}", file=sys.stderr)
        else:
            kept, varying = runs[0], []
            for other in runs[1:]:
                kept, v = _common(kept, other)
                varying += v
            result["checks"][check.name] = {"output": kept, "timing_dependent": sorted(set(varying))}
            print(f"[{i}/{len(chosen)}] {check.name}: {time.monotonic() - t0:.0f} s"
                  + (f", {len(set(varying))} timing-dependent entries dropped" if varying else ""), file=sys.stderr)
        out.write_text(json.dumps(result, indent=1, sort_keys=True))
    return result


def _commit(repo: Path) -> str | None:
    proc = subprocess.run(["git", "-C", str(repo), "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
    return proc.stdout.strip() or None


def _differences(a: Any, b: Any, path: str = "") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out = [f"{path}.{k}: only in the first" for k in a.keys() - b.keys()]
        out += [f"{path}.{k}: only in the second" for k in b.keys() - a.keys()]
        for k in a.keys() & b.keys():
            out += _differences(a[k], b[k], f"{path}.{k}")
        return out
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in _differences(x, y, f"{path}[{i}]")]
    return [] if json.dumps(a) == json.dumps(b) else [f"{path}: {json.dumps(a)[:80]} != {json.dumps(b)[:80]}"]


def compare(first: dict[str, Any], second: dict[str, Any]) -> dict[str, Any]:
    """Per check: identical, or the differing paths (timing-dependent entries of either side excluded)."""
    report: dict[str, Any] = {}
    for name in sorted(first["checks"].keys() | second["checks"].keys()):
        a, b = first["checks"].get(name), second["checks"].get(name)
        if a is None or b is None:
            report[name] = {"identical": False, "differences": ["recorded on one side only"]}
            continue
        if "error" in a or "error" in b:
            report[name] = {"identical": False, "differences": [f"failed: {(a.get('error') or b.get('error'))}"]}
            continue
        skip = set(a["timing_dependent"]) | set(b["timing_dependent"])
        # Cleaned again, so a fingerprint recorded before a volatile key was known compares fairly.
        out_a, out_b = (_clean(x["output"], "", side.get("repo", "")) for x, side in ((a, first), (b, second)))
        diffs = [d for d in _differences(out_a, out_b)
                 if not any(d.lstrip(".").startswith(s) for s in skip)]
        report[name] = {"identical": not diffs, "differences": diffs[:20], "n_differences": len(diffs)}
    return report


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.bench.behaviour_check", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    rec = sub.add_parser("record", help="run the fixed-seed commands and write their fingerprint")
    rec.add_argument("--out", required=True, type=Path, help="fingerprint JSON file to write")
    rec.add_argument("--repo", type=Path, default=REPO, help="checkout to run (default: this one)")
    rec.add_argument("--walk-uncertainty", default=None,
                     help="level of the walk world to name explicitly (e.g. 'pushes' after the world was renamed)")
    rec.add_argument("--update", action="store_true",
                     help="keep the checks already in --out that this run does not repeat")
    rec.add_argument("--only", default=None, help="comma-separated check names (default all: "
                     + ", ".join(c.name for c in CHECKS) + ")")
    cmp_ = sub.add_parser("compare", help="are two fingerprints bit-identical?")
    cmp_.add_argument("first", type=Path)
    cmp_.add_argument("second", type=Path)
    cmp_.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    if args.command == "record":
        only = set(args.only.split(",")) if args.only else None
        unknown = (only or set()) - {c.name for c in CHECKS}
        if unknown:
            parser.error(f"--only: unknown check(s) {', '.join(sorted(unknown))}")
        try:
            result = record(args.repo.resolve(), args.walk_uncertainty, only, args.out, args.update)
        except KeyboardInterrupt:
            print(f"behaviour_check: interrupted; the checks finished so far are in {args.out}", file=sys.stderr)
            return 130
        print(f"wrote {args.out}", file=sys.stderr)
        return 0 if all("error" not in c for c in result["checks"].values()) else 1
    try:
        first, second = (json.loads(p.read_text()) for p in (args.first, args.second))
    except (OSError, json.JSONDecodeError) as exc:
        print(f"behaviour_check: cannot read a fingerprint: {exc}", file=sys.stderr)
        return 2
    report = compare(first, second)
    if args.json:
        print(json.dumps(report, indent=1))
    else:
        for name, r in report.items():
            print(f"{name:22s} {'identical' if r['identical'] else 'DIFFERS'}")
            for d in r["differences"]:
                print(f"    {d}")
    return 0 if all(r["identical"] for r in report.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
