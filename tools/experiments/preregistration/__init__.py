"""Pre-registered experiments: the design fixed in a committed TOML file before any result is seen.

``load_preregistration(path)`` reads and validates the file (errors name the file, the key and
what is allowed) and records where it came from: the commit that last changed it, and whether the
copy read differs from that commit. The experiment's report names that commit; a file that is not
committed, or was changed after its commit, makes the run "exploratory" (a changed world or design
is a new file with a new name, never an edit of a registered one).
"""

from __future__ import annotations

import subprocess
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from sim_bridge.walk_uncertainty import LATER_FIELDS_NEUTRAL, UncertaintyConfig, resolve_uncertainty

# How cases (c) and (e) may pair a correction with a state (tools.experiments.walk.PAIRINGS).
PAIRINGS: tuple[str, ...] = ("same_tick", "reaction_delay")
# The registered design of figure 4.17 on the servo world.
FIG417_SERVO = Path(__file__).with_name("fig417_servo.toml")


class PreregistrationError(ValueError):
    """A pre-registration file that cannot be used: ``file: key: problem (allowed: ...)``."""

    def __init__(self, file: Path | str, key: str, problem: str, allowed: str = "") -> None:
        super().__init__(f"{file}: {key}: {problem}" + (f" (allowed: {allowed})" if allowed else ""))


@dataclass(frozen=True)
class Provenance:
    """Where the design came from.

    Attributes:
        path: the file read.
        commit: the commit that last changed the file (None: never committed).
        changed_since_commit: the file read differs from that commit (or is not committed).
    """

    path: str
    commit: str | None
    changed_since_commit: bool

    @property
    def status(self) -> str:
        """"pre-registered" when the file read is the committed one, else "exploratory"."""
        return "exploratory" if self.commit is None or self.changed_since_commit else "pre-registered"

    def as_dict(self) -> dict[str, Any]:
        return {"path": self.path, "commit": self.commit, "changed_since_commit": self.changed_since_commit,
                "status": self.status}


@dataclass(frozen=True)
class Fig417Design:
    """Figure 4.17's registered design (every key of the file's tables; see the file's comments)."""

    world: UncertaintyConfig
    robot_seeds: tuple[int, ...]
    runs_per_case: int
    first_evaluation_seed: int
    max_seconds: float
    cases: tuple[str, ...]
    train_minutes: float
    session_seconds: float
    teacher: dict[str, Any]
    advice_seeds: int
    advice_seconds: float
    advice_candidates: tuple[tuple[str, tuple[float, ...]], ...]
    lwr_bandwidth: float
    k_sigma: float
    every_n_ticks: int
    delay_max_lag_s: float
    primary_test: str
    hold: bool
    pairing: str
    alpha: float
    provenance: Provenance


def file_provenance(path: Path) -> Provenance:
    """The last commit that wrote ``path``'s content and whether the working copy differs from it
    (git; None outside a repository). A commit that only moved the file (a rename, content
    unchanged) did not write it: the registration's commit stays the one that did."""
    path = Path(path).resolve()
    cwd = path.parent

    def git(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, check=False)

    # The commit, then the file's path (from the repository's top) as that commit wrote it.
    res = git("log", "-1", "--follow", "--diff-filter=AM", "--format=%H", "--name-only", "--", path.name)
    lines = [ln for ln in res.stdout.splitlines() if ln.strip()] if res.returncode == 0 else []
    if len(lines) < 2:
        return Provenance(str(path), None, True)
    commit, written_as = lines[0], lines[-1]
    committed = subprocess.run(["git", "show", f"{commit}:{written_as}"], cwd=cwd, capture_output=True, check=False)
    changed = committed.returncode != 0 or committed.stdout != path.read_bytes()
    return Provenance(str(path), commit, changed)


def _get(table: dict[str, Any], file: Path, section: str, key: str, kind: type, low: float | None = None,
         high: float | None = None) -> Any:
    if key not in table:
        raise PreregistrationError(file, f"{section}.{key}", "missing")
    value = table[key]
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if not isinstance(value, kind) or isinstance(value, bool) and kind is not bool:
        raise PreregistrationError(file, f"{section}.{key}", f"{value!r} is not a {kind.__name__}")
    if low is not None and value < low or high is not None and value > high:
        raise PreregistrationError(file, f"{section}.{key}", f"{value!r} out of range", f"[{low}, {high}]")
    return value


def load_preregistration(path: Path | str = FIG417_SERVO) -> Fig417Design:
    """Read and validate a figure 4.17 pre-registration file."""
    file = Path(path)
    try:
        data = tomllib.loads(file.read_text())
    except FileNotFoundError:
        raise PreregistrationError(file, "(file)", "not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise PreregistrationError(file, "(file)", f"not TOML: {exc}") from None
    sections = ("world", "robots", "evaluation", "teaching", "advice", "policy", "delay", "test")
    for s in sections:
        if not isinstance(data.get(s), dict):
            raise PreregistrationError(file, s, "missing table")
    unknown = sorted(set(data) - set(sections))
    if unknown:
        raise PreregistrationError(file, unknown[0], "unknown table", ", ".join(sections))
    world_table = dict(data["world"])
    known = {f.name for f in fields(UncertaintyConfig)}
    missing = sorted(known - set(world_table) - {"robot_seed"} - set(LATER_FIELDS_NEUTRAL))
    if missing:
        # The world's numbers are written out in full: a registered world must not follow later code.
        raise PreregistrationError(file, f"world.{missing[0]}", "missing (every UncertaintyConfig field is written out)")
    try:
        world = resolve_uncertainty({"level": "none", **LATER_FIELDS_NEUTRAL, **world_table})
    except ValueError as exc:
        raise PreregistrationError(file, "world", str(exc)) from None
    robots = data["robots"].get("robot_seeds")
    if not isinstance(robots, list) or len(robots) < 1 or not all(isinstance(r, int) and r >= 0 for r in robots):
        raise PreregistrationError(file, "robots.robot_seeds", f"{robots!r}", "a list of integers >= 0")
    ev, te, ad, po, de, ts = (data[s] for s in ("evaluation", "teaching", "advice", "policy", "delay", "test"))
    cases = _get(ev, file, "evaluation", "cases", str)
    if not cases or set(cases) - set("abcdef"):
        raise PreregistrationError(file, "evaluation.cases", f"{cases!r}", "letters of abcdef")
    raw_candidates = _get(ad, file, "advice", "candidates", list)
    candidates = []
    for i, c in enumerate(raw_candidates):
        if (not isinstance(c, dict) or not isinstance(c.get("operator"), str)
                or not isinstance(c.get("values"), list)):
            raise PreregistrationError(file, f"advice.candidates[{i}]", f"{c!r}", '{operator = "...", values = [...]}')
        candidates.append((c["operator"], tuple(float(v) for v in c["values"])))
    teacher = te.get("teacher", {})
    if not isinstance(teacher, dict):
        raise PreregistrationError(file, "teaching.teacher", f"{teacher!r} is not a table")
    primary = _get(ts, file, "test", "primary", str)
    # Optional (files registered before they existed mean the defaults: hold, same-tick pairing).
    hold = _get(po, file, "policy", "hold", bool) if "hold" in po else True
    pairing = _get(po, file, "policy", "pairing", str) if "pairing" in po else "same_tick"
    if pairing not in PAIRINGS:
        raise PreregistrationError(file, "policy.pairing", f"{pairing!r}", ", ".join(PAIRINGS))
    return Fig417Design(
        world=world,
        robot_seeds=tuple(robots),
        runs_per_case=_get(ev, file, "evaluation", "runs_per_case", int, 1),
        first_evaluation_seed=_get(ev, file, "evaluation", "first_seed", int, 0),
        max_seconds=_get(ev, file, "evaluation", "max_seconds", float, 1.0, 3600.0),
        cases=tuple(c for c in "abcdef" if c in cases),
        train_minutes=_get(te, file, "teaching", "train_minutes", float, 0.01, 600.0),
        session_seconds=_get(te, file, "teaching", "session_seconds", float, 1.0, 3600.0),
        teacher=dict(teacher),
        advice_seeds=_get(ad, file, "advice", "seeds", int, 1),
        advice_seconds=_get(ad, file, "advice", "seconds", float, 1.0, 3600.0),
        advice_candidates=tuple(candidates),
        lwr_bandwidth=_get(po, file, "policy", "lwr_bandwidth", float, 1e-6),
        k_sigma=_get(po, file, "policy", "k_sigma", float, 0.0),
        every_n_ticks=_get(po, file, "policy", "every_n_ticks", int, 1),
        delay_max_lag_s=_get(de, file, "delay", "max_lag_s", float, 0.02, 5.0),
        primary_test=primary,
        hold=hold,
        pairing=pairing,
        alpha=_get(ts, file, "test", "alpha", float, 1e-6, 0.5),
        provenance=file_provenance(file),
    )
