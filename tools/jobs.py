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
of the four. One progress bar per stage on stderr (:mod:`tools.progress`), or one for a whole
pipeline (:meth:`JobRunner.one_bar`).

A pipeline whose stages depend on each other (an advice search before the teaching on its cycle,
say) runs as a graph (:func:`run_graph`): every stage starts as soon as the stages it needs are
done, and the workers take the most urgent waiting job first, so they stay busy to the end.
With a result cache (:mod:`tools.result_cache`) only the jobs whose inputs changed run.

Ctrl-C: the first SIGINT stops the pool's workers (or cancels the cluster's jobs and closes a
local cluster) at once and raises :class:`Interrupted`, which holds the runs finished so far;
the experiment prints and saves its partial table from them and exits with 130
(:func:`report_interrupted`). Pool workers ignore SIGINT themselves, so a terminal's Ctrl-C
(sent to the whole process group) leaves no traceback from them.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import heapq
import itertools
import json
import logging
import multiprocessing as mp
import os
import re
import signal
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future
from concurrent.futures import as_completed as as_completed_futures
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tools.progress import progress
from tools.report import print_report
from tools.result_cache import ResultCache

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


class _Aborted(RuntimeError):
    """The runner was stopped (Ctrl-C, or another stage failed) while this job waited or ran."""


class JobRunner:
    """Runs jobs in order-preserving stages; a context manager that releases its workers in ``__exit__``.

    With a ``cache`` (:class:`tools.result_cache.ResultCache`), a stage's jobs whose function is
    :func:`~tools.result_cache.cacheable` are looked up first; only the misses run, and their
    results are stored. Stages may be started from several threads at once (:func:`run_graph`):
    the pool's workers then take the waiting job of the highest priority first (Dask: its own
    ``priority``), so no worker idles while any stage has work.
    """

    def __init__(self, *, workers: int = 1, cluster: str | None = None, max_tasks_per_child: int | None = None,
                 cache: ResultCache | None = None) -> None:
        if int(workers) < 1:
            raise ValueError(f"--workers {workers}: must be >= 1")
        self.workers = int(workers)
        self.cluster = parse_cluster(cluster)
        self.max_tasks_per_child = max_tasks_per_child
        self.cache = cache
        self.finished: dict[str, list[tuple[Any, Any]]] = {}
        self._pool: Any = None
        self._client: Any = None
        self._local_cluster: Any = None
        self._local_pids: list[int] = []
        self._lock = threading.RLock()
        self._waiting: list[tuple[int, int, Callable[[Any], Any], Any, Future]] = []
        self._running: set[Future] = set()
        self._seq = itertools.count()
        self._aborted = False
        self._stages: dict[int, tuple[str, list[Any], dict[int, Any]]] = {}
        self._thread = threading.local()
        self._bar: Any = None
        self._bar_expected = 0
        self._bar_seen = 0
        self._bar_cached = 0
        # Worker occupancy (pool and serial): seconds jobs held a worker, and when each started.
        self.busy_s = 0.0
        self.jobs_run = 0
        # Where the jobs run here spent their time, part by part, as the jobs themselves report it
        # (a result dict's "cost_s"; a result served from the cache was not run and adds nothing).
        self.cost_s: Counter[str] = Counter()
        self._started_at: dict[Future, float] = {}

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
        if abort:
            self._fail_waiting()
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

    def _fail_waiting(self) -> None:
        """Stop every job not yet finished: their stages (in other threads) end with _Aborted."""
        with self._lock:
            self._aborted = True
            futures = [w[-1] for w in self._waiting] + list(self._running)
            self._waiting.clear()
            self._running.clear()
            self._started_at.clear()
        for fut in futures:
            if not fut.done():
                fut.set_exception(_Aborted("the runner was stopped"))

    def _submit(self, fn: Callable[[Any], Any], job: Any, priority: int) -> Future:
        """A pool job, queued by priority (then first come), started when a worker is free."""
        fut: Future = Future()
        with self._lock:
            if self._aborted:
                raise _Aborted("the runner was stopped")
            heapq.heappush(self._waiting, (-priority, next(self._seq), fn, job, fut))
            self._start_waiting()
        return fut

    def _start_waiting(self) -> None:
        # Under self._lock. One job per worker in flight, so a later, more urgent job is not
        # stuck behind jobs already handed to the pool.
        while self._waiting and len(self._running) < self.workers and self._pool is not None:
            _, _, fn, job, fut = heapq.heappop(self._waiting)
            if not fut.set_running_or_notify_cancel():
                continue
            self._running.add(fut)
            self._started_at[fut] = time.monotonic()
            self._pool.apply_async(fn, (job,), callback=functools.partial(self._settle, fut, True),
                                   error_callback=functools.partial(self._settle, fut, False))

    def _settle(self, fut: Future, ok: bool, value: Any) -> None:
        with self._lock:
            if fut not in self._running:
                return  # aborted meanwhile
            self._running.discard(fut)
            self._count_busy(time.monotonic() - self._started_at.pop(fut))
            self._start_waiting()
        if ok:
            fut.set_result(value)
        else:
            fut.set_exception(value)

    def _unordered(self, fn: Callable[[Any], Any], jobs: Sequence[Any], todo: Sequence[int],
                   priority: int) -> Iterator[tuple[int, Any]]:
        """(job index, result) of the jobs ``todo`` as they finish."""
        if self._client is not None:
            from distributed import as_completed

            futures = self._client.map(fn, [jobs[i] for i in todo], pure=False, priority=priority)
            index = {f.key: i for f, i in zip(futures, todo)}
            try:
                for fut in as_completed(futures):
                    yield index[fut.key], fut.result()
            finally:
                self._client.cancel(futures)
        elif self._pool is not None:
            index = {self._submit(fn, jobs[i], priority): i for i in todo}
            for fut in as_completed_futures(index):
                yield index[fut], fut.result()
        else:
            for i in todo:
                t0 = time.monotonic()
                result = fn(jobs[i])
                with self._lock:
                    self._count_busy(time.monotonic() - t0)
                yield i, result

    def _count_busy(self, seconds: float) -> None:
        # Under self._lock.
        self.busy_s += seconds
        self.jobs_run += 1

    def _count_cost(self, result: Any) -> None:
        # Under self._lock.
        parts = result.get("cost_s") if isinstance(result, dict) else None
        if isinstance(parts, dict):
            self.cost_s.update({str(k): float(v) for k, v in parts.items()})

    def occupancy(self, span_s: float) -> dict[str, Any]:
        """How busy the workers were over ``span_s`` seconds of a run: the seconds jobs held a
        worker over ``workers * span_s`` (``busy_share``; 1.0: no worker ever waited). A job's
        time on a pool counts from its hand-over to its result's return, so the share also
        holds the pool's hand-over costs. None for a cluster (its scheduler queues the jobs).

        ``cost_s``: the seconds the jobs run here reported per part (their results' ``cost_s``,
        e.g. an episode's ``physics``), and ``cost_share`` each part over ``busy_s`` (None for a
        cluster): how much of the workers' time a part such as PyBullet's stepping took."""
        with self._lock:
            busy, n, cost = self.busy_s, self.jobs_run, dict(sorted(self.cost_s.items()))
        if self.cluster is not None:
            return {"kind": self.kind, "busy_share": None, "cost_s": cost, "cost_share": None}
        return {"kind": self.kind, "workers": self.workers, "jobs_run": n, "busy_s": busy, "span_s": span_s,
                "busy_share": busy / (self.workers * span_s) if span_s > 0 else None, "cost_s": cost,
                "cost_share": {k: v / busy for k, v in cost.items()} if busy > 0 else None}

    @contextlib.contextmanager
    def one_bar(self, label: str, expected_jobs: int) -> Iterator[Any]:
        """One progress bar for every stage started inside, of about ``expected_jobs`` jobs.

        The bar counts the jobs that run (those served from the cache leave its total and are
        counted in its postfix), so its ETA is of the work left; the total grows when the
        stages turn out to have more jobs than expected."""
        with progress(max(1, expected_jobs), label) as bar:
            with self._lock:
                self._bar, self._bar_expected, self._bar_seen, self._bar_cached = bar, int(expected_jobs), 0, 0
            try:
                yield bar
            finally:
                with self._lock:
                    self._bar = None
                if bar.n and bar.total != bar.n:
                    bar.total = bar.n
                    bar.refresh()

    def _claim(self, n_jobs: int, n_cached: int) -> None:
        """Count a stage's jobs on the shared bar (under self._lock)."""
        bar = self._bar
        self._bar_seen += n_jobs
        self._bar_cached += n_cached
        computed = self._bar_seen - self._bar_cached
        bar.total = max(1, computed + max(0, self._bar_expected - self._bar_seen))
        if self._bar_cached:
            bar.set_postfix_str(f"{self._bar_cached} cached", refresh=False)

    def map(self, fn: Callable[[Any], Any], jobs: Sequence[Any], stage: str, *,
            priority: int | None = None) -> list[Any]:
        """``[fn(job) for job in jobs]``, run where this runner runs, with a progress bar.

        ``priority`` (default: that of the graph node calling, else 0): higher runs first when
        several stages wait for the workers.

        Raises:
            Interrupted: Ctrl-C; the workers are stopped first, and the exception holds the
                runs of every stage finished so far.
        """
        jobs = list(jobs)
        if self._aborted:
            raise _Aborted("the runner was stopped")
        priority = getattr(self._thread, "priority", 0) if priority is None else int(priority)
        where: list[Any] = [None] * len(jobs)
        done: dict[int, Any] = {}
        if self.cache is not None:
            for i, job in enumerate(jobs):
                where[i], hit, value = self.cache.fetch(fn, job)
                if hit:
                    done[i] = value
        todo = [i for i in range(len(jobs)) if i not in done]
        token = next(self._seq)
        with self._lock:
            self._stages[token] = (stage, jobs, done)
            shared = self._bar
            if shared is not None:
                self._claim(len(jobs), len(done))
        try:
            with contextlib.nullcontext(shared) if shared is not None else progress(len(jobs), stage) as bar:
                if shared is None and done:
                    bar.update(len(done))
                for i, result in self._unordered(fn, jobs, todo, priority):
                    if where[i] is not None:
                        self.cache.store(where[i], fn, result)
                    with self._lock:  # stages in other threads count on the same bar
                        done[i] = result
                        self._count_cost(result)
                        bar.update()
        except KeyboardInterrupt:
            t0 = time.monotonic()
            stop = self.interrupted(stage)
            log.warning("Ctrl-C: stopped the %s workers in %.2f s; %d of %d runs of %r had finished",
                        self.kind, time.monotonic() - t0, len(done), len(jobs), stage)
            raise stop from None
        with self._lock:
            del self._stages[token]
            self.finished.setdefault(stage, []).extend((jobs[i], done[i]) for i in range(len(jobs)))
        return [done[i] for i in range(len(jobs))]

    def interrupted(self, stage: str | None = None) -> Interrupted:
        """Stop the workers at once; an :class:`Interrupted` with every stage's finished runs
        (those of stages still under way included) and the stage named (default: the latest
        started of those under way, else "driver")."""
        self.close(abort=True)
        with self._lock:
            finished = {k: list(v) for k, v in self.finished.items()}
            under_way = list(self._stages.values())
        for name, jobs, done in under_way:
            finished.setdefault(name, []).extend((jobs[i], done[i]) for i in sorted(dict(done)))
        if stage is None:
            stage = under_way[-1][0] if under_way else "driver"
        return Interrupted(stage, finished)


@dataclass(frozen=True)
class Node:
    """One stage of a :func:`run_graph`: ``run(inputs)`` gets the results of ``needs`` by name;
    the jobs it maps get ``priority`` (the critical path's stages the highest)."""

    run: Callable[[dict[str, Any]], Any]
    needs: tuple[str, ...] = ()
    priority: int = 0


def prefixed(nodes: dict[str, Node], prefix: str) -> dict[str, Node]:
    """A graph's nodes renamed ``prefix + name`` (their needs too), each still handed its needs
    by the old names: several graphs joined into one keep apart."""
    def unprefixed(run: Callable[[dict[str, Any]], Any]) -> Callable[[dict[str, Any]], Any]:
        return lambda done: run({k[len(prefix):]: v for k, v in done.items()})

    return {prefix + name: Node(unprefixed(node.run), tuple(prefix + n for n in node.needs), node.priority)
            for name, node in nodes.items()}


def graph_order(nodes: dict[str, Node]) -> list[str]:
    """The nodes in an order where each comes after its needs (ties: the order given)."""
    for name, node in nodes.items():
        unknown = [n for n in node.needs if n not in nodes]
        if unknown:
            raise ValueError(f"stage {name!r} needs unknown stages {unknown}")
    order: list[str] = []
    placed: set[str] = set()
    while len(order) < len(nodes):
        ready = [n for n in nodes if n not in placed and all(d in placed for d in nodes[n].needs)]
        if not ready:
            raise ValueError(f"the stages {sorted(set(nodes) - placed)} need each other in a circle")
        order.append(ready[0])
        placed.add(ready[0])
    return order


def run_graph(runner: JobRunner, nodes: dict[str, Node]) -> dict[str, Any]:
    """Run every node once its needs are done; each node's result by name.

    On one core (a serial runner) the nodes run one after another in :func:`graph_order`. With
    a pool or a cluster each node runs in its own driver thread as soon as its needs are done,
    so the stages' jobs share the workers by priority and none waits for an unrelated stage.

    Raises:
        Interrupted: Ctrl-C (the workers stopped, the finished runs of every stage kept).
        Exception: the first node's error (the other stages are stopped).
    """
    order = graph_order(nodes)
    results: dict[str, Any] = {}
    if runner.kind == "serial":
        for name in order:
            results[name] = nodes[name].run({n: results[n] for n in nodes[name].needs})
        return results
    cv = threading.Condition()
    errors: list[BaseException] = []
    started: set[str] = set()

    def body(name: str) -> None:
        runner._thread.priority = nodes[name].priority
        try:
            value = nodes[name].run({n: results[n] for n in nodes[name].needs})
        except BaseException as exc:  # handed to the main thread, which raises it
            with cv:
                errors.append(exc)
                cv.notify_all()
            return
        with cv:
            results[name] = value
            launch()
            cv.notify_all()

    def launch() -> None:
        # Under cv.
        for name in order:
            if name not in started and all(n in results for n in nodes[name].needs):
                started.add(name)
                threading.Thread(target=body, args=(name,), name=f"stage {name}", daemon=True).start()

    try:
        with cv:
            launch()
            while len(results) < len(nodes) and not errors:
                cv.wait(timeout=0.25)
    except KeyboardInterrupt:
        raise runner.interrupted() from None
    if errors:
        first = next((e for e in errors if not isinstance(e, _Aborted)), errors[0])
        runner.close(abort=True)
        raise first
    return results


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
