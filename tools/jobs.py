"""Where an experiment's episodes run: in this process, on a local process pool, or on a Dask cluster.

Every experiment command hands its jobs to one :class:`JobRunner` and gets the results back in
job order (the order of the seeds), whatever order they finished in, so a run gives the same
table on one core, on ``--workers N`` and on ``--cluster``:

- ``--workers 1`` (default): in this process, one job after another;
- ``--workers N``: a pool of N spawned processes on this machine;
- ``--cluster tcp://HOST:8786``: the Dask scheduler at that address (its workers need mrmc
  installed and the experiment's ``--out`` folder at the same path, e.g. on a shared disk);
- ``--cluster local:N``: a Dask ``LocalCluster`` of N worker processes on loopback.

A job is a module-level function of one picklable argument, so that it runs the same in any
of the four. One progress bar per stage on stderr (:mod:`tools.progress`).

Ctrl-C: the first SIGINT stops the pool's workers (or cancels the cluster's jobs and closes a
local cluster) at once and raises :class:`Interrupted`, which holds the runs finished so far;
the experiment prints and saves its partial table from them and exits with 130
(:func:`report_interrupted`). Pool workers ignore SIGINT themselves, so a terminal's Ctrl-C
(sent to the whole process group) leaves no traceback from them.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import multiprocessing as mp
import os
import re
import signal
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tools.progress import progress
from tools.report import print_report

log = logging.getLogger(__name__)

EXIT_INTERRUPTED = 130
_CLUSTER = re.compile(r"^(?:(?P<tcp>tcp://[^\s:/]+:\d{1,5})|local:(?P<local>\d+))$")
# How long a local Dask cluster may take to shut down after Ctrl-C.
_CLUSTER_CLOSE_S = 1.0


@dataclass
class Interrupted(Exception):
    """Ctrl-C stopped the jobs. ``finished``: every stage's finished ``(job, result)`` pairs so far,
    in job order per stage; ``stage`` the one that was running."""

    stage: str
    finished: dict[str, list[tuple[Any, Any]]] = field(default_factory=dict)

    def __str__(self) -> str:
        done = sum(len(v) for v in self.finished.values())
        return f"interrupted during {self.stage!r} after {done} finished runs"

    def results(self, stage: str | None = None) -> list[Any]:
        """The finished results of one stage (None: all stages, in the order they ran)."""
        stages = self.finished.values() if stage is None else [self.finished.get(stage, [])]
        return [r for pairs in stages for _, r in pairs]


def parse_cluster(text: str | None) -> str | None:
    """``tcp://HOST:PORT`` or ``local:N`` (N >= 1), else a ValueError naming the forms."""
    if text is None:
        return None
    m = _CLUSTER.match(text.strip())
    if m is None or (m.group("local") is not None and int(m.group("local")) < 1):
        raise ValueError(f"--cluster {text!r}: expected tcp://SCHEDULER_HOST:PORT (e.g. tcp://lab1:8786) or local:N")
    return text.strip()


def add_runner_arguments(parser: argparse.ArgumentParser, *, workers_default: int = 1) -> None:
    """``--workers`` and ``--cluster``, the same on every experiment command."""
    parser.add_argument("--workers", type=int, default=workers_default,
                        help=f"parallel processes on this machine (default {workers_default})")
    parser.add_argument("--cluster", default=None, metavar="tcp://HOST:8786|local:N",
                        help="run the episodes on a Dask cluster: a scheduler's address, or local:N for a "
                             "LocalCluster of N worker processes on loopback (overrides --workers)")


def runner_from_args(args: argparse.Namespace, *, max_tasks_per_child: int | None = None) -> JobRunner:
    """A runner for the parsed ``--workers`` / ``--cluster`` (ValueError if out of range)."""
    return JobRunner(workers=args.workers, cluster=parse_cluster(args.cluster), max_tasks_per_child=max_tasks_per_child)


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class JobRunner:
    """Runs jobs in order-preserving stages; a context manager that releases its workers in ``__exit__``."""

    def __init__(self, *, workers: int = 1, cluster: str | None = None, max_tasks_per_child: int | None = None) -> None:
        if int(workers) < 1:
            raise ValueError(f"--workers {workers}: must be >= 1")
        self.workers = int(workers)
        self.cluster = parse_cluster(cluster)
        self.max_tasks_per_child = max_tasks_per_child
        self.finished: dict[str, list[tuple[Any, Any]]] = {}
        self._pool: Any = None
        self._client: Any = None
        self._local_cluster: Any = None
        self._local_pids: list[int] = []

    @property
    def kind(self) -> str:
        """"serial", "pool", or the cluster's address."""
        return self.cluster or ("pool" if self.workers > 1 else "serial")

    def __enter__(self) -> JobRunner:
        if self.cluster is not None:
            self._start_cluster()
        elif self.workers > 1:
            self._pool = mp.get_context("spawn").Pool(self.workers, initializer=_ignore_sigint,
                                                      maxtasksperchild=self.max_tasks_per_child)
        return self

    def _start_cluster(self) -> None:
        from distributed import Client, LocalCluster

        if self.cluster.startswith("local:"):
            n = int(self.cluster.split(":", 1)[1])
            # The scheduler runs in this process: its INFO lines would drown the progress bar.
            logging.getLogger("distributed").setLevel(logging.WARNING)
            # Worker processes started while SIGINT is ignored keep ignoring it (Python and asyncio
            # install no handler then), so a terminal's Ctrl-C reaches only this process.
            previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
            try:
                self._local_cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                                   host="127.0.0.1", dashboard_address=None,
                                                   silence_logs=logging.ERROR)
            finally:
                signal.signal(signal.SIGINT, previous)
            self._client = Client(self._local_cluster)
            # Ctrl-C kills these at once (a running episode is not worth finishing).
            self._local_pids = list(self._client.run(os.getpid).values())
        else:
            self._client = Client(self.cluster, timeout=10)
        log.info("jobs run on the Dask cluster %s (%d workers)", self.cluster,
                 len(self._client.scheduler_info(n_workers=-1)["workers"]))

    def __exit__(self, *exc: object) -> None:
        self.close(abort=exc[0] is not None)

    def close(self, *, abort: bool = False) -> None:
        """Release the workers; ``abort`` stops them without waiting for queued work."""
        pool, self._pool = self._pool, None
        if pool is not None:
            if abort:
                pool.terminate()
            else:
                pool.close()
            pool.join()
        client, self._client = self._client, None
        cluster, self._local_cluster = self._local_cluster, None
        if abort:
            for pid in self._local_pids:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)
        self._local_pids = []
        for closable in (client, cluster):
            if closable is None:
                continue
            try:
                closable.close(timeout=_CLUSTER_CLOSE_S if abort else 10)
            except (TimeoutError, OSError, RuntimeError) as exc:
                if not abort:
                    raise
                log.warning("Dask did not close cleanly within %.0f s (%s); its processes end with this one",
                            _CLUSTER_CLOSE_S, type(exc).__name__)

    def _unordered(self, fn: Callable[[Any], Any], jobs: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        """(job index, result) as they finish."""
        if self._client is not None:
            from distributed import as_completed

            futures = self._client.map(fn, list(jobs), pure=False)
            index = {f.key: i for i, f in enumerate(futures)}
            try:
                for fut in as_completed(futures):
                    yield index[fut.key], fut.result()
            finally:
                self._client.cancel(futures)
        elif self._pool is not None:
            yield from self._pool.imap_unordered(_Indexed(fn), list(enumerate(jobs)))
        else:
            for i, job in enumerate(jobs):
                yield i, fn(job)

    def map(self, fn: Callable[[Any], Any], jobs: Sequence[Any], stage: str) -> list[Any]:
        """``[fn(job) for job in jobs]``, run where this runner runs, with a progress bar.

        Raises:
            Interrupted: Ctrl-C; the workers are stopped first, and the exception holds the
                runs of every stage finished so far.
        """
        done: dict[int, Any] = {}
        try:
            with progress(len(jobs), stage) as bar:
                for i, result in self._unordered(fn, jobs):
                    done[i] = result
                    bar.update()
        except KeyboardInterrupt:
            t0 = time.monotonic()
            self.finished[stage] = [(jobs[i], done[i]) for i in sorted(done)]
            self.close(abort=True)
            log.warning("Ctrl-C: stopped the %s workers in %.2f s; %d of %d runs of %r had finished",
                        self.kind, time.monotonic() - t0, len(done), len(jobs), stage)
            raise Interrupted(stage, dict(self.finished)) from None
        self.finished[stage] = [(jobs[i], done[i]) for i in range(len(jobs))]
        return [done[i] for i in range(len(jobs))]


class _Indexed:
    """``(i, job) -> (i, fn(job))`` for the pool (a picklable callable, unlike a closure)."""

    def __init__(self, fn: Callable[[Any], Any]) -> None:
        self.fn = fn

    def __call__(self, item: tuple[int, Any]) -> tuple[int, Any]:
        i, job = item
        return i, self.fn(job)


def run_command(runner: JobRunner, run: Callable[[JobRunner], dict[str, Any]],
                partial: Callable[[Interrupted], tuple[str, dict[str, Any]]], *, out: Path | None,
                as_json: bool) -> dict[str, Any] | int:
    """``run(runner)`` inside the runner; on Ctrl-C the partial report instead.

    Returns ``run``'s result, or the exit code 130 after ``partial(stop)`` -> (tables, result)
    was printed and saved (:func:`report_interrupted`). A Ctrl-C outside a stage's jobs (the
    driver fitting a policy, say) ends the same way, with the stages finished so far.
    """
    try:
        with runner:
            return run(runner)
    except Interrupted as exc:
        stop = exc
    except KeyboardInterrupt:
        runner.close(abort=True)
        stop = Interrupted("driver", dict(runner.finished))
    tables, result = partial(stop)
    return report_interrupted(stop, tables=tables, result=result, out=out, as_json=as_json)


def report_interrupted(stop: Interrupted, *, tables: str, result: dict[str, Any], out: Path | None,
                       as_json: bool) -> int:
    """Print and save the partial result of an interrupted experiment; the exit code (130).

    ``result`` gets an ``interrupted`` entry (stage, finished runs per stage); it is written to
    ``out/partial_results.json`` when ``out`` is given.
    """
    result = {**result, "interrupted": {"stage": stop.stage,
                                        "finished_runs": {k: len(v) for k, v in stop.finished.items()}}}
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        path = out / "partial_results.json"
        path.write_text(json.dumps(result, indent=1, default=str))
        result["partial_results"] = str(path)
    print_report("INTERRUPTED (Ctrl-C): partial results, the runs finished so far\n" + tables, result,
                 as_json=as_json)
    return EXIT_INTERRUPTED
