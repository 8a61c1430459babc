"""Executors: where runs execute.  The parent process alone writes the store.

Every executor yields :class:`~mtjo_bench.framework.runs.RunResult` objects as runs finish,
in completion order; results do not depend on the executor, since each run's
random stream is fixed by its spec.

The serial executor runs with the plugin host it is handed.  A host cannot cross a
process boundary: worker processes (process pool, Dask) build their own at their
entry point, :func:`execute_in_worker`, from the installed entry points.
"""

from __future__ import annotations

import multiprocessing as mp
import multiprocessing.connection
import os
import threading
import time
from abc import ABC, abstractmethod
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Iterable, Iterator

from .errors import ConfigError, ExecutorError
from .registry import PluginHost, get_host
from .runs import RunResult, RunSpec, execute_run

__all__ = ["Executor", "SerialExecutor", "ProcessExecutor", "make_executor", "execute_in_worker", "EXECUTORS"]


def execute_in_worker(spec: RunSpec) -> RunResult:
    """Entry point of a worker process: execute ``spec`` with the worker's own plugin host.

    The host is discovered through entry points once per process, so every plugin
    package must be installed where the worker runs.
    """
    return execute_run(spec, get_host())


class Executor(ABC):
    name: str = ""

    @abstractmethod
    def map(self, specs: Iterable[RunSpec]) -> Iterator[RunResult]:
        """Execute ``specs``, yielding each result as soon as it is ready."""

    def close(self) -> None:
        """Release resources (optional)."""


class SerialExecutor(Executor):
    """Every run in this process, one after the other, with the plugins of ``host``."""

    name = "serial"

    def __init__(self, *, host: PluginHost) -> None:
        self.host = host

    def map(self, specs: Iterable[RunSpec]) -> Iterator[RunResult]:
        for spec in specs:
            yield execute_run(spec, self.host)


def _exit_with_parent() -> None:
    """Pool-worker initializer: end this worker when the process that started it dies.

    Without it, a ``kill -9`` of the CLI leaves the workers (and through them the
    multiprocessing resource tracker) running.  The parent's sentinel becomes ready
    when it dies; a daemon thread waits on it and ends the worker at once.
    """
    parent = mp.parent_process()
    if parent is None or parent.sentinel is None:
        return

    def watch() -> None:
        mp.connection.wait([parent.sentinel])
        os._exit(70)  # EX_SOFTWARE: nobody is left to read this worker's results

    threading.Thread(target=watch, name="mtjo-exit-with-parent", daemon=True).start()


def worker_context():
    """The start method of local workers: ``forkserver`` with :mod:`mtjo_bench.framework.warm`
    preloaded where the platform has it (workers fork from a process that has discovered
    the plugins and run their warm-up hooks), else ``spawn``.

    Both start a worker from a clean state: nothing of the parent process (open
    stores, threads, the experiment) is inherited.
    """
    if "forkserver" in mp.get_all_start_methods():
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(["mtjo_bench.framework.warm"])
        return ctx
    return mp.get_context("spawn")


def _pool(ctx, workers: int) -> ProcessPoolExecutor:
    return ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_exit_with_parent)


# how long a worker gets to end after SIGTERM before it is killed (it only has to exit)
_TERMINATE_GRACE = 5.0


def _dead(procs, timeout: float | None = 0) -> list:
    """The sentinels of the processes of ``procs`` that have ended, waiting up to ``timeout``
    seconds (``None``: until all have) for all of them to end."""
    sentinels = [p.sentinel for p in procs]
    deadline = None if timeout is None else time.monotonic() + timeout
    while True:
        ready = mp.connection.wait(sentinels, timeout=0)
        if len(ready) == len(sentinels) or (deadline is not None and time.monotonic() >= deadline):
            return ready
        mp.connection.wait([s for s in sentinels if s not in ready],
                           timeout=None if deadline is None else max(0.0, deadline - time.monotonic()))


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """End a pool's workers now (an interrupted command does not wait for the runs in flight;
    they are not stored, and a resume runs them again).

    A worker can be ended between the length header and the body of a large result.
    The pool's reader thread then waits for the rest, and the pool cannot shut down: the
    parent holds a write end of the result pipe itself, so the pipe never reaches its
    end.  Once the workers are gone, that write end is closed: the reader gets
    end-of-file, takes the pool as broken and ends.
    """
    procs = list((getattr(pool, "_processes", None) or {}).values())
    # the sentinels tell who has ended without reaping (the pool's own thread reaps its workers)
    ended = _dead(procs)
    for proc in procs:
        if proc.sentinel not in ended:
            proc.terminate()
    if len(_dead(procs, _TERMINATE_GRACE)) < len(procs):
        for proc in procs:
            if proc.sentinel not in _dead([proc]):  # a plugin may have made it ignore SIGTERM
                proc.kill()
        _dead(procs, None)
    results = getattr(pool, "_result_queue", None)
    if results is not None:
        results._writer.close()  # unused in the parent: workers write results, the parent reads


# how often a waiting pool is checked for a dead worker whose death it has not noticed
_POLL = 1.0
# how long a worker may be dead before the pool counts as stuck (it notices at once
# when it can: a death it does not see within this time is a reader stuck in a result)
_STUCK_AFTER = 5.0


def _wait_done(pool: ProcessPoolExecutor, futures) -> set[Future]:
    """Wait until one of ``futures`` is done, as :func:`concurrent.futures.wait` does.

    A worker killed from outside (the OOM killer, ``kill -9``) between the header and the
    body of a result leaves the pool's reader waiting for the rest, and the pool never
    learns of the death.  A worker that stays dead for ``_STUCK_AFTER`` seconds without
    the pool breaking is taken as that case: the others are stopped and the pipe is
    closed (:func:`_stop_workers`), the pool breaks, and the runs in flight are retried
    one at a time, as after any worker death.
    """
    dead_since: float | None = None
    while True:
        done, _ = wait(futures, timeout=_POLL, return_when=FIRST_COMPLETED)
        if done:
            return done
        if not _dead(list((getattr(pool, "_processes", None) or {}).values())):
            dead_since = None
        elif dead_since is None:
            dead_since = time.monotonic()
        elif time.monotonic() - dead_since > _STUCK_AFTER:
            _stop_workers(pool)
            dead_since = None


class _WorkerStartFailed(Exception):
    """A worker process could not be started: its forkserver died, or a fork found no memory."""


def _submit(pool: ProcessPoolExecutor, spec: RunSpec) -> Future:
    """``pool.submit`` for one run; submitting may start a worker, and a start that fails is
    :class:`_WorkerStartFailed` (not the run's fault: the run is retried in a fresh pool)."""
    try:
        return pool.submit(execute_in_worker, spec)
    except (EOFError, OSError) as e:
        raise _WorkerStartFailed(f"{type(e).__name__}: {e}") from None


def _died(spec: RunSpec, detail: str) -> RunResult:
    return RunResult(spec=spec, status="failed", error=f"worker process died while executing this run ({detail})")


class ProcessExecutor(Executor):
    """A local process pool (workers start clean: :func:`worker_context`).

    Each worker discovers its plugins through entry points (:func:`execute_in_worker`).
    A worker that dies (killed, segfault, out of memory) breaks the pool; the runs
    that were in flight are then retried one at a time in a one-worker pool (a
    fresh one after each death), so the run that kills its worker is recorded as
    failed and the others go on.
    """

    name = "process"

    def __init__(self, *, jobs: int | None = None) -> None:
        self.jobs = jobs or os.cpu_count() or 1
        self._ctx = worker_context()

    def map(self, specs: Iterable[RunSpec]) -> Iterator[RunResult]:
        """Every run in a pool of ``jobs`` workers.

        A worker that cannot be started (its forkserver was killed: a new one is started with
        the next pool) ends that pool without blaming a run; the runs not yet returned go to a
        fresh pool.  Two such failures in a row, with no run returned between them, stop the
        experiment (:class:`ExecutorError`): every finished run is stored, the others pending.
        """
        remaining: dict[str, list[RunSpec]] = {}
        for s in specs:
            remaining.setdefault(s.key, []).append(s)
        failed_start: str | None = None
        while remaining:
            try:
                for res in self._pooled([s for group in remaining.values() for s in group]):
                    group = remaining[res.spec.key]
                    group.pop()
                    if not group:
                        del remaining[res.spec.key]
                    failed_start = None
                    yield res
                return
            except _WorkerStartFailed as e:
                if failed_start is not None:
                    raise ExecutorError(f"--executor process: cannot start a worker process ({e}); every finished "
                                        "run is stored and the others are still pending. Rerun the same command to "
                                        "resume, or use --executor serial") from None
                failed_start = str(e)

    def _pooled(self, pending: list[RunSpec]) -> Iterator[RunResult]:
        suspects: list[RunSpec] = []
        pool = _pool(self._ctx, min(self.jobs, len(pending)))
        try:
            futures: dict[Future, RunSpec] = {_submit(pool, s): s for s in pending}
            while futures:
                done = _wait_done(pool, futures)
                broken = False
                for f in done:
                    spec = futures.pop(f)
                    try:
                        res = f.result()
                    except BrokenProcessPool:
                        suspects.append(spec)
                        broken = True
                        continue
                    except Exception as e:  # noqa: BLE001 - e.g. a result that cannot be pickled back
                        res = RunResult(spec=spec, status="failed", error=f"worker could not return this run's result: "
                                                              f"{type(e).__name__}: {e}")
                    yield res
                if broken:
                    suspects.extend(futures.values())
                    futures.clear()
        except (KeyboardInterrupt, SystemExit, _WorkerStartFailed):
            # Ctrl-C or SIGTERM of this process alone, or a pool that cannot start its workers:
            # the runs in flight are not awaited
            _stop_workers(pool)
            raise
        finally:
            # if the consumer stops early, runs not yet started are dropped
            pool.shutdown(wait=True, cancel_futures=True)
        yield from self._isolated(suspects)

    def _isolated(self, specs: list[RunSpec]) -> Iterator[RunResult]:
        """One run at a time in a one-worker pool, so a break is the fault of that run."""
        pool: ProcessPoolExecutor | None = None
        try:
            for spec in specs:
                if pool is None:
                    pool = _pool(self._ctx, 1)
                try:
                    future = _submit(pool, spec)
                    _wait_done(pool, [future])
                    res = future.result()
                except _WorkerStartFailed:
                    raise
                except BrokenProcessPool as e:
                    res = _died(spec, str(e) or type(e).__name__)
                    pool.shutdown(wait=True)
                    pool = None  # the next run gets a fresh worker
                except Exception as e:  # noqa: BLE001 - e.g. a result that cannot be pickled back
                    res = RunResult(spec=spec, status="failed", error=f"worker could not return this run's result: "
                                                          f"{type(e).__name__}: {e}")
                yield res
        except (KeyboardInterrupt, SystemExit, _WorkerStartFailed):
            if pool is not None:
                _stop_workers(pool)
            raise
        finally:
            if pool is not None:
                pool.shutdown(wait=True, cancel_futures=True)


EXECUTORS = ("serial", "process", "dask")


def make_executor(name: str | None, *, host: PluginHost, jobs: int | None = None,
                  scheduler: str | None = None) -> Executor:
    """The executor ``name``; ``None`` (no ``--executor`` given) is a process pool, or
    serial in this process when ``jobs == 1`` (a one-worker pool only adds a worker
    start and pickling; ``--executor process --jobs 1`` still gives one).  ``host``
    serves the serial executor; workers build their own."""
    if name is None:
        name = "serial" if jobs == 1 else "process"
    if name == "serial":
        return SerialExecutor(host=host)
    if name == "process":
        return ProcessExecutor(jobs=jobs)
    if name == "dask":
        from .dask_executor import DaskExecutor

        return DaskExecutor(jobs=jobs, scheduler=scheduler)
    raise ConfigError(f"--executor: unknown executor {name!r}; choose one of {', '.join(EXECUTORS)}")
