"""Running experiments on Dask: a local cluster, or any ``dask.distributed`` scheduler.

Each run is one Dask task calling :func:`mtjo_bench.framework.executors.execute_in_worker`
on a worker; results come back to the single parent process in completion order, and
the parent writes the store.  Workers find plugins through entry points (each worker
process builds its own host on first use), so mtjo-bench and every plugin
package must be installed in each worker's environment.

A worker that dies while running a task (segfault, ``os._exit``, out of memory)
makes the scheduler retry the task on another worker; a task that kills
``allowed_failures + 1`` workers is given up with :class:`distributed.KilledWorker`
and recorded as a failed run, while the other runs go on.
"""

from __future__ import annotations

import contextlib
import logging
import os
import secrets
import signal
import threading
from typing import Any, Iterable, Iterator

from .errors import ConfigError, ExecutorError
from .executors import Executor, _died, execute_in_worker
from .runs import RunResult, RunSpec

__all__ = ["DaskExecutor"]

_MISSING = ("--executor dask needs dask.distributed, which is not installed: "
            "pip install 'mtjo-bench[dask]' (or pip install 'dask[distributed]')")


@contextlib.contextmanager
def _sigint_held() -> Iterator[None]:
    """Hold SIGINT back from this thread, and from every thread and process started meanwhile.

    A terminal's Ctrl-C goes to the whole process group, the local cluster's worker
    processes included, and each of them printed its own traceback.  The signal mask is
    inherited by threads and (through fork and exec) processes: the cluster's event-loop
    thread starts inside this block, and the worker processes it starts, now or when a
    nanny restarts one, never receive SIGINT.  This process does: a Ctrl-C that comes
    meanwhile waits and is delivered when the block ends, and the command stops as usual.
    """
    if not hasattr(signal, "pthread_sigmask") or threading.current_thread() is not threading.main_thread():
        yield
        return
    from multiprocessing import resource_tracker

    # started now, not by the cluster: starting it unblocks SIGINT in the thread that does
    resource_tracker.ensure_running()
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _import_distributed() -> Any:
    try:
        import distributed
    except ImportError as e:
        raise ConfigError(f"{_MISSING} ({e})") from None
    return distributed


class DaskExecutor(Executor):
    """Execute runs as Dask tasks.

    Parameters
    ----------
    jobs : int, optional
        Worker processes of the local cluster (default: the number of cores).
        Ignored when ``scheduler`` is given: the remote cluster has its own workers.
    scheduler : str, optional
        Address of a running scheduler (``tcp://host:8786``).  Without it a
        ``LocalCluster`` of single-threaded worker processes is started on
        127.0.0.1, dashboard disabled, and shut down by :meth:`close`.
    allowed_failures : int, optional
        Local cluster only: how many workers a task may kill and still be
        retried; it is given up as failed when it kills one more.  Default: Dask's
        ``distributed.scheduler.allowed-failures`` setting (3 unless configured,
        e.g. by ``DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES``).
    connect_timeout : float
        Seconds to wait for the scheduler at ``scheduler``.
    """

    name = "dask"

    def __init__(self, *, jobs: int | None = None, scheduler: str | None = None,
                 allowed_failures: int | None = None, connect_timeout: float = 30.0) -> None:
        self._distributed = _import_distributed()
        if jobs is not None and jobs < 1:
            raise ConfigError(f"--jobs must be at least 1, got {jobs}")
        if allowed_failures is not None and allowed_failures < 0:
            raise ConfigError(f"allowed_failures must be >= 0, got {allowed_failures}")
        self.jobs = jobs or os.cpu_count() or 1
        self.scheduler = scheduler
        self.allowed_failures = allowed_failures
        self.connect_timeout = connect_timeout
        self._cluster: Any = None
        self._client: Any = None
        self._tornado_level: int | None = None  # tornado's callback-error level before map() quieted it
        # keys are derived from run keys; the token keeps two clients of one
        # shared scheduler from colliding on a stale task of the same key
        self._token = secrets.token_hex(4)

    # ------------------------------------------------------------ lifecycle
    def _connect(self) -> Any:
        if self._client is not None:
            return self._client
        import dask

        d = self._distributed
        if self.scheduler is None:
            allowed = self.allowed_failures
            if allowed is None:
                allowed = dask.config.get("distributed.scheduler.allowed-failures")
            # one task per single-threaded worker at a time: when a worker dies,
            # only the run it was executing is counted as suspicious
            with dask.config.set({"distributed.scheduler.allowed-failures": allowed,
                                  "distributed.scheduler.worker-saturation": 1.0}):
                self._local_cluster(d)  # sets self._cluster
            self._client = d.Client(self._cluster, set_as_default=False)
        else:
            try:
                # an address Dask cannot parse is refused before a Client exists (a failed one spends a minute
                # closing itself when it is collected)
                from distributed.comm.addressing import parse_address, parse_host_port
                from distributed.comm.registry import get_backend

                scheme, location = parse_address(self.scheduler)
                get_backend(scheme)
                if scheme in ("tcp", "tls", "ws", "wss"):  # a host without a port failed inside Client, slowly
                    parse_host_port(location)
                self._client = d.Client(self.scheduler, set_as_default=False, timeout=self.connect_timeout)
            except (OSError, ValueError, TypeError) as e:  # unreachable, or an address Dask cannot parse
                raise ConfigError(f"--scheduler {self.scheduler}: cannot connect to the Dask scheduler "
                                  f"({e}). Start it with `dask scheduler` and check the address.") from None
        return self._client

    def connect(self) -> None:
        """Connect to the scheduler now (``ConfigError`` when it cannot be reached), not at the first run."""
        self._connect()

    def _local_cluster(self, d: Any) -> None:
        """Start the local cluster into ``self._cluster``."""
        try:
            with _sigint_held():  # kept inside: a Ctrl-C held back meanwhile arrives as the block ends
                self._cluster = d.LocalCluster(
                    n_workers=self.jobs, threads_per_worker=1, processes=True,
                    host="127.0.0.1", scheduler_port=0, dashboard_address=None,
                    worker_dashboard_address=None,
                    # no dashboard; the scheduler's small HTTP endpoint (health,
                    # metrics) on a random loopback port instead of the fixed 8787
                    scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"},
                )
        except (RuntimeError, OSError) as e:  # a worker process failed to start, no free port
            raise ConfigError(f"--executor dask: cannot start a local Dask cluster of {self.jobs} "
                              f"worker(s) on 127.0.0.1 ({e}). Try fewer --jobs or --executor process.") from None

    def close(self) -> None:
        if self._client is not None:
            self._client.close()
            self._client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None
        if self._tornado_level is not None:
            logging.getLogger("tornado.application").setLevel(self._tornado_level)
            self._tornado_level = None

    # ------------------------------------------------------------ running
    def map(self, specs: Iterable[RunSpec]) -> Iterator[RunResult]:
        pending = list(specs)
        if not pending:
            return
        d = self._distributed
        client = self._connect()
        # a Ctrl-C inside one of distributed's blocking calls schedules a cancel callback on its event
        # loop that can itself fail (a NameError inside distributed's sync/cancel was seen) and log a
        # traceback beside the command's one line: tornado's callback errors stay quiet until close()
        callbacks = logging.getLogger("tornado.application")
        if self._tornado_level is None:
            self._tornado_level = callbacks.level
            callbacks.setLevel(logging.CRITICAL)
        futures = {
            client.submit(execute_in_worker, s, key=f"mtjo-run-{s.key}-{self._token}", pure=False): s
            for s in pending
        }
        retried: set[str] = set()
        try:
            done = d.as_completed(list(futures), loop=client.loop)
            for fut in done:
                spec = futures.pop(fut)
                if spec.key not in retried and self._killed_workers(fut):
                    # Dask counts a worker's death against every task it held, so a run that only shared
                    # a worker with a crashing one can be given up too: each is tried once more, under a
                    # new key; a run that kills its workers again is the culprit (the numbers of a run
                    # that finishes are the same: they depend on its spec alone)
                    retried.add(spec.key)
                    again = client.submit(execute_in_worker, spec, key=f"mtjo-run-{spec.key}-{self._token}-again",
                                          pure=False)
                    futures[again] = spec
                    done.add(again)
                    fut.release()
                    continue
                yield self._result(fut, spec, again=spec.key in retried)
                fut.release()
        finally:
            # the consumer stopped early (interrupt, store error); a lost scheduler has dropped them already
            if futures and client.status == "running":
                # the command says in one line what stopped it: the client's loggers stay quiet from here on,
                # as after a lost scheduler
                for name in ("distributed.client", "distributed.utils"):
                    logging.getLogger(name).setLevel(logging.CRITICAL)
                client.cancel(list(futures))

    def _killed_workers(self, fut: Any) -> bool:
        """Whether Dask gave ``fut``'s task up for the workers that died while it held it."""
        return getattr(fut, "status", None) == "error" and isinstance(fut.exception(), self._distributed.KilledWorker)

    def _result(self, fut: Any, spec: RunSpec, again: bool = False) -> RunResult:
        # a result whose worker died before it was fetched is recomputed by the
        # scheduler; result() waits for that instead of reporting it as lost
        try:
            return fut.result()
        except self._distributed.KilledWorker as exc:
            n = exc.allowed_failures + 1
            twice = ", and again when tried once more" if again else ""
            return _died(spec, f"Dask gave the task up after it killed {n} worker{'s' if n != 1 else ''}, "
                               f"last {exc.last_worker.address}{twice}")
        except self._distributed.utils.CancelledError as exc:  # FutureCancelledError since 2024.x
            # nobody here cancelled it (that happens only after the consumer stopped): the task
            # was dropped by the scheduler, or with the connection to it, and never ran to an end
            raise self._lost_scheduler(getattr(exc, "reason", exc)) from None
        except Exception as exc:  # noqa: BLE001 - recorded as the run's error
            raised_in_task = getattr(fut, "status", None) == "error"  # the task itself raised, on a worker
            if not raised_in_task and (isinstance(exc, OSError) or
                                       (self._client is not None and self._client.status != "running")):
                # fetching the result failed with the connection (Dask's CommClosedError and
                # timeouts are OSErrors): the loss can reach a finished task's fetch before it
                # cancels the pending tasks
                raise self._lost_scheduler(f"{type(exc).__name__}: {exc}") from None
            # execute_run turns every plugin exception into a failed result, so what
            # arrives here is infrastructure (an unpicklable result)
            return RunResult(spec=spec, status="failed", error=f"Dask task failed: {type(exc).__name__}: {exc}")

    def _lost_scheduler(self, reason: Any) -> ExecutorError:
        # closing the client cancels its attempts to reconnect, and Dask logs each cancelled
        # attempt as an error with its traceback, some of them after close() has returned: the
        # one line about the loss says it all, so the client's logging stays quiet from here on
        for name in ("distributed.client", "distributed.utils"):
            logging.getLogger(name).setLevel(logging.CRITICAL)
        where = f"at {self.scheduler}" if self.scheduler else "of the local cluster"
        return ExecutorError(f"--executor dask: lost the Dask scheduler {where} ({reason}); every finished run is "
                             "stored and the others are still pending. Restart the scheduler (or give another "
                             "--scheduler) and rerun the same command to resume")
