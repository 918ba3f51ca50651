"""``mrmc bench policy``: per-query cost of the walk's correction policies.

Synthetic but walk-like demonstrations: 52 phases, AccX/AccY on the V2 count scale swinging
with the phase plus noise, corrections a non-linear function of them plus teacher noise
(the shape of fig. 4.14). Each policy is fitted from ``--points`` demonstrations, then
queried ``--queries`` times per repetition at fresh walk-like states; the reported p50/p99
are the medians over ``--repeats`` repetitions. Fit times are measured once per policy.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from typing import Any

import numpy as np

log = logging.getLogger(__name__)

CYCLE_LENGTH = 52


def synthetic_demonstrations(n_points: int, *, seed: int = 0) -> dict[str, np.ndarray]:
    """Walk-like (phases, acc counts (N, 2), torso angles (N, 2), joint (N, 4) and task (N, 4) corrections)."""
    rng = np.random.default_rng(seed)
    phases = rng.integers(0, CYCLE_LENGTH, n_points)
    w = 2.0 * np.pi * phases / CYCLE_LENGTH
    acc = np.column_stack([3.0 * np.sin(2 * w) + rng.normal(0, 4.0, n_points),
                           10.0 * np.sin(w) + rng.normal(0, 6.0, n_points)])
    acc = np.clip(np.rint(acc), -128, 127)
    angles = acc / 64.0 * 0.5
    joint = np.column_stack([-0.004 * acc[:, 0] + 0.02 * np.tanh(acc[:, 0] / 10), -0.003 * acc[:, 1],
                             -0.004 * acc[:, 0], -0.003 * acc[:, 1] + 0.01]) + rng.normal(0, 0.01, (n_points, 4))
    task = np.column_stack([-0.0005 * acc[:, 1], -0.0007 * acc[:, 0], -0.0005 * acc[:, 1], -0.0007 * acc[:, 0]])
    task = task + rng.normal(0, 0.002, (n_points, 4))
    return {"phases": phases, "acc": acc, "angles": angles, "joint": joint, "task": task}


def _time_queries(fn, states: np.ndarray) -> np.ndarray:
    out = np.empty(states.shape[0])
    clock = time.perf_counter_ns
    for i in range(states.shape[0]):
        s = states[i]
        t0 = clock()
        fn(s)
        out[i] = clock() - t0
    return out / 1e3


def run_bench(*, n_points: int = 25_000, queries: int = 2000, repeats: int = 5, seed: int = 0) -> dict[str, Any]:
    """The JSON object of ``mrmc bench policy --json``."""
    from robot_side.walk.policies import fit_lwr, fit_normal_fit, hand_tuned_linear

    data = synthetic_demonstrations(n_points, seed=seed)
    t0 = time.perf_counter()
    lwr = fit_lwr(data["phases"], data["acc"], data["task"], cycle_length=CYCLE_LENGTH)
    fit_lwr_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    nf = fit_normal_fit(data["acc"], data["joint"])
    fit_nf_s = time.perf_counter() - t0
    linear = hand_tuned_linear()
    q = synthetic_demonstrations(queries, seed=seed + 1)
    lwr_states = np.column_stack([q["phases"], q["acc"]]).astype(float)
    cases = {"lwr_us": (lwr.correction, lwr_states), "nf_us": (nf.correction, q["acc"].astype(float)),
             "linear_us": (linear.correction, q["angles"].astype(float))}
    result: dict[str, Any] = {"n_points": int(n_points), "queries": int(queries), "repeats": int(repeats)}
    for key, (fn, states) in cases.items():
        for s in states[:50]:  # warm caches and numpy's dispatch before timing
            fn(s)
        p50, p99 = [], []
        for _ in range(repeats):
            us = _time_queries(fn, states)
            p50.append(np.percentile(us, 50))
            p99.append(np.percentile(us, 99))
        result[key] = {"p50": float(np.median(p50)), "p99": float(np.median(p99))}
        log.info("%s p50 %.2f us, p99 %.2f us", key, result[key]["p50"], result[key]["p99"])
    result["fit_s"] = {"lwr": fit_lwr_s, "nf": fit_nf_s}
    result["lwr_points_per_phase"] = float(n_points / CYCLE_LENGTH)
    log.info("fit: lwr %.3f s, nf %.3f s over %d points", fit_lwr_s, fit_nf_s, n_points)
    return result


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--points", type=int, default=25_000, help="demonstration points per policy")
    parser.add_argument("--queries", type=int, default=2000, help="queries per repetition")
    parser.add_argument("--repeats", type=int, default=5, help="repetitions (medians are reported)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the synthetic demonstrations")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def main(args: argparse.Namespace) -> int:
    if args.points < 1 or args.queries < 1 or args.repeats < 1:
        log.error("--points, --queries and --repeats must be >= 1")
        return 2
    result = run_bench(n_points=args.points, queries=args.queries, repeats=args.repeats, seed=args.seed)
    if args.json:
        sys.stdout.write(json.dumps(result) + "\n")
    else:
        for key in ("lwr_us", "nf_us", "linear_us"):
            print(f"{key[:-3]:>7}: p50 {result[key]['p50']:8.2f} us   p99 {result[key]['p99']:8.2f} us", file=sys.stderr)
    return 0
