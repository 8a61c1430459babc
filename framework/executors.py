"""Executors: where runs execute.  The parent process alone writes the store.

Every executor yields :class:`~mtjo_bench.framework.runs.RunResult` objects as runs finish,
in completion order; results do not depend on the executor, since each run's
random stream is fixed by its spec.

The serial executor runs with the plugin host it is handed.  A host cannot cross a
process boundary: worker processes (process pool, Dask) build their own at their
entry point, :func:`execute_in_worker`, from the installed entry points.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import multiprocessing.connection
import os
import signal
import threading
import time
import traceback
from abc import ABC, abstractmethod
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Callable, Iterable, Iterator

from .errors import ConfigError, ExecutorError
from .registry import PluginHost, get_host
from .runs import RunResult, RunSpec, execute_run, package_version

__all__ = ["Executor", "SerialExecutor", "ProcessExecutor", "make_executor", "execute_in_worker", "EXECUTORS"]


def execute_in_worker(spec: RunSpec) -> RunResult:
    """Entry point of a worker process: execute ``spec`` with the worker's own plugin host.

    The host is discovered through entry points once per process, so every plugin
    package must be installed where the worker runs.
    """
    try:
        return execute_run(spec, get_host())
    except KeyboardInterrupt:
        # a local pool worker takes no Ctrl-C (_ignore_sigint; the parent stops it), and a Dask worker
        # runs its tasks off the main thread, where Python delivers no signal: a KeyboardInterrupt
        # there was raised by a plugin, and fails this run, not the experiment
        if signal.getsignal(signal.SIGINT) is not _ignore_sigint and \
                threading.current_thread() is threading.main_thread():
            raise
        return _interrupted_by_plugin(spec, "in a worker process, where no Ctrl-C arrives (the parent stops "
                                            "its workers)")


def _interrupted_by_plugin(spec: RunSpec, where: str) -> RunResult:
    """The failed run of a KeyboardInterrupt no signal caused (a plugin raised it ``where``),
    with its traceback (call inside the ``except``)."""
    return RunResult(spec=spec, status="failed", version=package_version(),
                     error=traceback.format_exc() + f"a plugin raised KeyboardInterrupt {where}: the run is failed")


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
        warmed: set[str] = set()
        with _ctrl_c_marked() as pressed:
            for spec in specs:
                name = spec.config.problem.name
                if name not in warmed:  # as a pool worker starts warm: a problem's first run is not timed loading
                    warmed.add(name)
                    self.host.warm_up([name])
                try:
                    res = execute_run(spec, self.host)
                except KeyboardInterrupt as e:
                    # Ctrl-C, or the CLI's SIGTERM (marked from_signal), stops the experiment; one that no
                    # signal caused (of any subclass) was raised by a plugin, and fails its run (as in a worker)
                    if pressed() or getattr(e, "from_signal", False):
                        raise
                    res = _interrupted_by_plugin(spec, "with no Ctrl-C pressed")
                yield res


@contextlib.contextmanager
def _ctrl_c_marked() -> Iterator[Callable[[], bool]]:
    """While active, Ctrl-C is recorded before it raises KeyboardInterrupt as Python's own handler
    does; yields whether one came.  Only in the main thread with Python's default handler in place
    (another handler, the caller's, is left alone: then every KeyboardInterrupt counts as Ctrl-C)."""
    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        yield lambda: True
        return
    came = []

    def on_sigint(signum, frame) -> None:
        came.append(signum)
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGINT, on_sigint)
    try:
        yield lambda: bool(came)
    finally:
        # put back what was there, unless someone installed a handler of their own meanwhile (kept), or
        # the generator is closed off the main thread (where no handler can be set; ours only records)
        if threading.current_thread() is threading.main_thread() and signal.getsignal(signal.SIGINT) is on_sigint:
            signal.signal(signal.SIGINT, previous)


def _ignore_sigint(signum, frame) -> None:
    """A pool worker's SIGINT handler: nothing (the parent, which took the Ctrl-C too, stops its workers)."""


def _exit_with_parent() -> None:
    """Pool-worker initializer: end this worker when the process that started it dies.

    Without it, a ``kill -9`` of the CLI leaves the workers (and through them the
    multiprocessing resource tracker) running.  The parent's sentinel becomes ready
    when it dies; a daemon thread waits on it and ends the worker at once.
    """
    # Ctrl-C reaches the parent, which stops its workers; a worker that also took it would end its
    # run with a KeyboardInterrupt the parent cannot tell from a plugin's.  A Python handler, not
    # SIG_IGN: a program a plugin starts gets the default back at exec and still stops on Ctrl-C
    signal.signal(signal.SIGINT, _ignore_sigint)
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


def _start_forkserver(ctx) -> None:
    """Start ``ctx``'s fork server (if it is not running) in the folder that holds the
    ``mtjo_bench`` this process imported.

    The fork server is a ``python -c`` process: its path starts with its working folder,
    and it imports the preloaded modules before any worker tells it the parent's path. Run
    from a checkout with the package installed, it found the checkout's ``mtjo_bench/``
    first, so the workers ran other code than the parent (or none: before its subpackages
    were found beside it, every run failed).  Started there, it imports what the parent
    imported; each worker then takes the parent's working folder and path as usual.
    """
    if ctx.get_start_method() != "forkserver":
        return
    from multiprocessing import forkserver

    import mtjo_bench

    home = os.path.dirname(os.path.dirname(os.path.abspath(mtjo_bench.__file__)))
    here = os.getcwd()
    os.chdir(home)
    try:
        forkserver.ensure_running()
    finally:
        os.chdir(here)


def _pool(ctx, workers: int) -> ProcessPoolExecutor:
    _start_forkserver(ctx)
    return ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_exit_with_parent)


# how long a worker gets to end after SIGTERM before it is killed (it only has to exit)
_TERMINATE_GRACE = 5.0
# the pause before a pool replaces one whose workers could not be started
_RESTART_PAUSE = 0.5
# how long a forkserver that broke the pool may take to become a process that can be waited for
_FORKSERVER_EXIT_WAIT = 0.5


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
    try:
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
    finally:  # also when a second Ctrl-C cuts the grace period short
        results = getattr(pool, "_result_queue", None)
        if results is not None:
            results._writer.close()  # unused in the parent: workers write results, the parent reads


# how often a waiting pool is checked for a dead worker whose death it has not noticed
_POLL = 1.0
# how long a worker may be dead before the pool counts as stuck (it notices at once
# when it can: a death it does not see within this time is a reader stuck in a result)
_STUCK_AFTER = 5.0


def _end_pipe_holders(pool: ProcessPoolExecutor) -> None:
    """Kill the processes other than this one that hold the pool's result pipe open.

    Once the workers are gone, such a process is one a plugin started in a worker without
    ``exec`` (a fork) and left running: it inherited the pipe, so the pool's reader never
    reaches its end.  Found through ``/proc`` (Linux); elsewhere nothing is done.
    """
    results = getattr(pool, "_result_queue", None)
    if results is None or results._reader.closed:
        return
    try:
        pipe = os.readlink(f"/proc/self/fd/{results._reader.fileno()}")
    except OSError:
        return
    me = os.getpid()
    for name in os.listdir("/proc"):
        if not name.isdigit() or int(name) == me:
            continue
        try:
            held = any(os.readlink(f"/proc/{name}/fd/{fd}") == pipe for fd in os.listdir(f"/proc/{name}/fd"))
        except OSError:  # gone, or not ours to look at
            continue
        if held:
            try:
                os.kill(int(name), signal.SIGKILL)
            except OSError:  # gone meanwhile
                pass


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
    stopped = False
    while True:
        done, _ = wait(futures, timeout=_POLL, return_when=FIRST_COMPLETED)
        if done:
            return done
        if not _dead(list((getattr(pool, "_processes", None) or {}).values())):
            dead_since = None
        elif dead_since is None:
            dead_since = time.monotonic()
        elif time.monotonic() - dead_since > _STUCK_AFTER:
            if stopped:  # the pipe has a writer besides the workers: a process one of them started
                _end_pipe_holders(pool)
            else:
                _stop_workers(pool)
                stopped = True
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


def _forkserver_gone(ctx) -> bool:
    """Whether the forkserver that starts ``ctx``'s workers has ended (its workers then all end
    with it, and no run is to blame).  Looked at without reaping it: the next pool's start
    reaps it and starts a new one."""
    if ctx.get_start_method() != "forkserver":
        return False
    from multiprocessing import forkserver

    pid = getattr(forkserver._forkserver, "_forkserver_pid", None)
    if pid is None:
        return False
    # a killed forkserver closes its pipes (which breaks the pool) a moment before it can be
    # waited for: look again for a while before taking it as alive (a worker's own death
    # costs that while, once per break)
    deadline = time.monotonic() + _FORKSERVER_EXIT_WAIT
    while True:
        try:
            if os.waitid(os.P_PID, pid, os.WEXITED | os.WNOHANG | os.WNOWAIT) is not None:
                return True
        except ChildProcessError:  # reaped already
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.02)


def _no_forkserver_to_blame(ctx) -> None:
    """After a break: :class:`_WorkerStartFailed` when the forkserver died (no run is at fault)."""
    if _forkserver_gone(ctx):
        raise _WorkerStartFailed("the forkserver that starts the workers died")


def _died(spec: RunSpec, detail: str) -> RunResult:
    return RunResult(spec=spec, status="failed", error=f"worker process died while executing this run ({detail})")


def _unreturned(spec: RunSpec, e: Exception) -> RunResult:
    return RunResult(spec=spec, status="failed", error=f"worker could not return this run's result: "
                                                       f"{type(e).__name__}: {e}")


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

        A pool that breaks is replaced: the runs it had in flight are retried one at a time
        (:meth:`_isolated`), the runs it had not started go to a fresh pool.  A worker that
        cannot be started, or a forkserver that died (taking every worker with it), blames no
        run: the runs not yet returned go to a fresh pool (and a fresh forkserver).  Two
        rounds in a row that return no run stop the experiment (:class:`ExecutorError`):
        every finished run is stored, the others pending.
        """
        remaining: dict[str, list[RunSpec]] = {}
        for s in specs:
            remaining.setdefault(s.key, []).append(s)
        idle: str | None = None  # why the last round returned no run
        while remaining:
            results = self._pooled([s for group in remaining.values() for s in group])
            returned = False
            why = "its workers died before they took a run"
            try:
                for res in results:
                    group = remaining[res.spec.key]
                    group.pop()
                    if not group:
                        del remaining[res.spec.key]
                    returned = True
                    yield res
            except _WorkerStartFailed as e:
                why = str(e)
                time.sleep(_RESTART_PAUSE)  # a forkserver just killed may not be reapable yet
            finally:
                results.close()  # the consumer stopped early: end the pool now, not when collected
            if returned or not remaining:
                idle = None
                continue
            if idle is not None:
                raise ExecutorError(f"--executor process: cannot start a worker process ({why}); every finished "
                                    "run is stored and the others are still pending. Rerun the same command to "
                                    "resume, or use --executor serial")
            idle = why

    def _pooled(self, pending: list[RunSpec]) -> Iterator[RunResult]:
        """Run ``pending`` in one pool until it breaks, keeping ``jobs + 1`` runs submitted at a
        time (a break then makes at most that many suspects); after a break, the suspects one
        at a time, and the runs never submitted are left to :meth:`map`."""
        suspects: list[RunSpec] = []
        todo = iter(pending)
        pool = _pool(self._ctx, min(self.jobs, len(pending)))
        broken = False
        try:
            futures: dict[Future, RunSpec] = {}

            def top_up() -> bool:
                """Submit runs until ``jobs + 1`` are in flight; False when the pool broke meanwhile."""
                while len(futures) < self.jobs + 1:
                    spec = next(todo, None)
                    if spec is None:
                        return True
                    try:
                        futures[_submit(pool, spec)] = spec
                    except BrokenProcessPool:  # a worker died as this run was submitted: it never started
                        return False
                return True

            broken = not top_up()
            while futures:
                done = _wait_done(pool, futures)
                for f in done:
                    spec = futures.pop(f)
                    try:
                        res = f.result()
                    except BrokenProcessPool:
                        suspects.append(spec)
                        broken = True
                        continue
                    except Exception as e:  # noqa: BLE001 - e.g. a result that cannot be pickled back
                        res = _unreturned(spec, e)
                    yield res
                if broken:
                    suspects.extend(futures.values())
                    futures.clear()
                elif not top_up():
                    broken = True
            if broken:
                _no_forkserver_to_blame(self._ctx)
        except (KeyboardInterrupt, SystemExit, GeneratorExit, _WorkerStartFailed):
            # Ctrl-C or SIGTERM of this process alone, a consumer that stopped, or a pool that
            # cannot start its workers: the runs in flight are not awaited
            broken = True
            raise
        finally:
            # ended, not awaited; after a break the pool ends its workers with SIGTERM and joins
            # them, and one that ignores SIGTERM is killed here
            if broken:
                _stop_workers(pool)
            pool.shutdown(wait=True, cancel_futures=True)
        yield from self._isolated(suspects)

    def _isolated(self, specs: list[RunSpec]) -> Iterator[RunResult]:
        """One run at a time in a one-worker pool, so a break is the fault of that run
        (unless the forkserver died with it)."""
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
                    _no_forkserver_to_blame(self._ctx)
                    res = _died(spec, str(e) or type(e).__name__)
                    _stop_workers(pool)
                    pool.shutdown(wait=True)
                    pool = None  # the next run gets a fresh worker
                except Exception as e:  # noqa: BLE001 - e.g. a result that cannot be pickled back
                    res = _unreturned(spec, e)
                yield res
        except (KeyboardInterrupt, SystemExit, GeneratorExit, _WorkerStartFailed):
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
