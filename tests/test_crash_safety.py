"""Crash safety of ``mtjo-bench run``, with real processes, signals and file systems.

* the CLI killed with SIGKILL mid-experiment (serial; process executor with its
  whole process group), then rerun: every run stored exactly once, db intact;
* a worker process that dies (``os._exit`` inside a plugin found by entry points):
  that run is stored as failed, every other run is ok;
* a read-only output folder / database and a full disk: one clear message,
  exit code 2, nothing already stored lost or changed;
* a database of another schema version, a foreign SQLite file, a non-database
  file: one clear message naming the file, the file unchanged byte for byte.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from typing import Callable

import pytest

from mtjo_bench.framework.config import load_experiment, resolve_experiment
from mtjo_bench.framework.errors import StoreError
from mtjo_bench.framework.executors import SerialExecutor
from mtjo_bench.framework.experiment import run_experiment
from mtjo_bench.framework.runs import execute_run, expand_runs
from mtjo_bench.framework.registry import get_host
from mtjo_bench.framework.store import DB_NAME, ResultStore

from _inproc import cli_here

HOST = get_host()
QUICK = os.environ.get("MTJO_QUICK", "") == "1"
# a guard against a hung subprocess, never a speed check: far above any run time on a loaded machine
HANG_GUARD = 1800.0
PY = sys.executable
IS_ROOT = hasattr(os, "geteuid") and os.geteuid() == 0


# ---------------------------------------------------------------- helpers
def write_config(path: Path, *, name: str = "crash", runs: int = 2, iterations: int = 20,
                 problems: tuple[str, ...] = ("sphere",), algorithms: str | None = None,
                 population: int = 20) -> Path:
    algos = algorithms or textwrap.dedent("""
        [[algorithms]]
        label = "TJO"
        optimizer = "tjo"

        [[algorithms]]
        label = "RS"
        optimizer = "random_search"
    """)
    probs = "".join(f'\n[[problems]]\nname = "{p}"\nparams = {{ dim = 10 }}\n' for p in problems)
    path.write_text(f'name = "{name}"\nruns = {runs}\nseed = 7\npopulation = {population}\n\n'
                    f"[budget]\niterations = {iterations}\n{probs}\n{algos}")
    return path


def cli(*args: str, env: dict[str, str] | None = None, timeout: float = HANG_GUARD) -> subprocess.CompletedProcess:
    return subprocess.run([PY, "-m", "mtjo_bench.framework.cli", *args], capture_output=True, text=True,
                          env=env, timeout=timeout)


def run_cmd(cfg: Path, out: Path, executor: str = "serial", *extra: str) -> list[str]:
    return [PY, "-m", "mtjo_bench.framework.cli", "run", str(cfg), "--out", str(out), "--executor", executor,
            "--quiet", "--no-report", *extra]


def per_key_counts(db: Path) -> dict[tuple[str, str, int], int]:
    with sqlite3.connect(db) as con:
        rows = con.execute("SELECT label, problem, run_index, COUNT(*) FROM runs GROUP BY 1, 2, 3").fetchall()
    con.close()
    return {(a, b, int(c)): int(n) for a, b, c, n in rows}


def integrity(db: Path) -> str:
    con = sqlite3.connect(db)
    try:
        return con.execute("PRAGMA integrity_check").fetchone()[0]
    finally:
        con.close()


def stored_ok(db: Path) -> int:
    """Runs stored as ok so far, read while another process may be writing (0 before the db exists)."""
    if not db.exists():
        return 0
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=60)
    try:
        return con.execute("SELECT COUNT(*) FROM runs WHERE status='ok'").fetchone()[0]
    except sqlite3.OperationalError:  # schema not created yet by the writer
        return 0
    finally:
        con.close()


def populate(cfg: Path, out: Path) -> None:
    """Store a finished experiment in ``out`` (in-process: setup, not under test)."""
    summary = run_experiment(load_experiment(cfg, host=HOST), out, executor=SerialExecutor(host=HOST))
    assert summary.failed == 0 and summary.ok == summary.total


def sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def snapshot(db: Path) -> list[tuple]:
    """Every stored run with its results and histories, for before/after comparison."""
    con = sqlite3.connect(db)
    try:
        return con.execute(
            "SELECT r.key, r.status, r.total_fitness, r.agents_json, h.agent, h.history_json FROM runs r "
            "LEFT JOIN histories h ON h.key = r.key ORDER BY r.key, h.agent").fetchall()
    finally:
        con.close()


def kill_midway(cmd: list[str], db: Path, *, at_least: int, group: bool) -> int:
    """Start ``cmd``, SIGKILL it (or its process group) once ``at_least`` runs are stored.

    Returns the pid of the killed CLI (with ``group``, also its process-group id).
    """
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=group)
    deadline = time.monotonic() + HANG_GUARD
    try:
        while stored_ok(db) < at_least:
            assert proc.poll() is None, f"finished before it could be killed: {proc.stderr.read()}"
            assert time.monotonic() < deadline, "no run was stored in time"
            time.sleep(0.02)
        if group:
            os.killpg(proc.pid, signal.SIGKILL)
        else:
            os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=HANG_GUARD)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    return proc.pid


def live_group_members(pgid: int) -> list[int]:
    """Processes of process group ``pgid`` that are not zombies."""
    alive = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:  # the process ended while we looked
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if int(fields[2]) == pgid and fields[0] != "Z":
            alive.append(int(d.name))
    return alive


# ---------------------------------------------------------------- kill -9 of the CLI
# big enough that the CLI is still running when a few runs are stored
KILL_RUNS = 4 if QUICK else 12
KILL_ITERS = 150 if QUICK else 300


def _kill_and_resume(tmp_path: Path, executor: str, extra: tuple[str, ...], group: bool) -> None:
    """Kill ``executor`` mid-experiment, then rerun the same command to finish it."""
    cfg = write_config(tmp_path / "big.toml", runs=KILL_RUNS, iterations=KILL_ITERS,
                       problems=("sphere", "rastrigin"))
    out = tmp_path / "out"
    db = out / DB_NAME
    expected = 2 * 2 * KILL_RUNS
    cmd = run_cmd(cfg, out, executor, *extra)
    pid = kill_midway(cmd, db, at_least=3, group=group)
    if group:  # the workers went down with the parent
        deadline = time.monotonic() + 10
        while survivors := live_group_members(pid):
            assert time.monotonic() < deadline, f"workers survived the kill: {survivors}"
            time.sleep(0.1)
    before = sum(per_key_counts(db).values())
    assert 3 <= before < expected, "the kill did not land mid-experiment"

    res = subprocess.run(cmd, capture_output=True, text=True, timeout=HANG_GUARD)
    assert res.returncode == 0, res.stderr
    assert f"{before} already stored" in res.stdout
    counts = per_key_counts(db)
    assert len(counts) == expected and set(counts.values()) == {1}
    assert integrity(db) == "ok"
    with ResultStore(out, create=False) as store:
        assert store.count_runs() == {"ok": expected}
        hist = store.history_frame()
    # every stored run has its complete history (run row and history commit together)
    assert hist.groupby(["problem", "label", "run"]).size().eq(KILL_ITERS + 1).all()
    assert len(hist.groupby(["problem", "label", "run"])) == expected


@pytest.mark.slow
def test_sigkill_of_serial_cli_then_resume_stores_every_run_once(tmp_path):
    _kill_and_resume(tmp_path, "serial", (), group=False)


@pytest.mark.slow
def test_sigkill_of_process_group_then_resume_stores_every_run_once(tmp_path):
    _kill_and_resume(tmp_path, "process", ("--jobs", "2"), group=True)


def _signal_mid_run_then_resume(tmp_path: Path, executor: str, send: Callable[[int], None],
                                extra: tuple[str, ...] = ("--jobs", "2"),
                                before_resume: Callable[[Path], None] | None = None) -> tuple[int, str]:
    """Start a long experiment in its own session, ``send(pid)`` once 3 runs are stored, wait for
    the CLI and its workers to end, call ``before_resume(db)``, resume, and check that every run
    is stored exactly once.  The stopped CLI's exit code and stderr."""
    cfg = write_config(tmp_path / "big.toml", runs=KILL_RUNS, iterations=KILL_ITERS, problems=("sphere", "rastrigin"))
    out = tmp_path / "out"
    db = out / DB_NAME
    cmd = run_cmd(cfg, out, executor, *extra)
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    deadline = time.monotonic() + HANG_GUARD
    try:
        while stored_ok(db) < 3:
            assert proc.poll() is None, f"finished before it could be stopped: {proc.stderr.read()}"
            assert time.monotonic() < deadline, "no run was stored in time"
            time.sleep(0.02)
        send(proc.pid)
        err = proc.communicate(timeout=HANG_GUARD)[1]
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    deadline = time.monotonic() + 30
    while survivors := live_group_members(proc.pid):  # its workers went with it
        assert time.monotonic() < deadline, f"workers survived: {survivors}"
        time.sleep(0.1)
    if before_resume is not None:
        before_resume(db)
    before = sum(per_key_counts(db).values())
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=HANG_GUARD)
    assert res.returncode == 0, res.stderr
    assert f"{before} already stored" in res.stdout
    counts = per_key_counts(db)
    assert len(counts) == 2 * 2 * KILL_RUNS and set(counts.values()) == {1} and integrity(db) == "ok"
    return proc.returncode, err


@pytest.mark.slow
@pytest.mark.parametrize("executor", ["serial", "process"])
def test_sigterm_of_the_cli_stops_cleanly_then_resume_stores_every_run_once(tmp_path, executor):
    # the CLI alone, as a service manager does
    code, err = _signal_mid_run_then_resume(tmp_path, executor, lambda pid: os.kill(pid, signal.SIGTERM))
    assert code == 143, err
    assert err.strip().splitlines() == ["mtjo-bench: terminated (SIGTERM); finished runs are stored, rerun the "
                                        "same command to resume"], err


@pytest.mark.slow
@pytest.mark.parametrize("executor", ["process", "dask"])
def test_ctrl_c_in_a_terminal_is_one_line_from_the_whole_process_group(tmp_path, executor):
    """A terminal's Ctrl-C goes to every process of the foreground group: the CLI and its
    workers (the Dask cluster's too).  Only the CLI answers: no worker's traceback."""
    if executor == "dask":
        pytest.importorskip("distributed")
    code, err = _signal_mid_run_then_resume(tmp_path, executor, lambda pid: os.killpg(pid, signal.SIGINT))
    assert code == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert err.strip().splitlines()[-1] == ("mtjo-bench: interrupted; finished runs are stored, rerun the same "
                                           "command to resume"), err


def _free_port() -> int:
    import socket
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _dask_cluster(address: str, port: int) -> list[subprocess.Popen]:
    """A Dask scheduler on ``port`` and two single-threaded workers, each in its own session."""
    sched = subprocess.Popen([PY, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", str(port),
                              "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                             start_new_session=True)
    worker = subprocess.Popen([PY, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1", "--nworkers", "2",
                               "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True)
    return [sched, worker]


def _end(procs: list[subprocess.Popen]) -> None:
    for proc in procs:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


@pytest.mark.slow
def test_a_lost_dask_scheduler_stops_the_experiment_in_one_line_and_fails_no_run(tmp_path):
    """The runs the scheduler took with it are nobody's fault: they stay pending (not stored as
    failed, which the report would count against their optimizer), and a rerun computes them."""
    pytest.importorskip("distributed")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    cluster = _dask_cluster(address, port)

    def restart(db: Path) -> None:
        with sqlite3.connect(db) as con:
            statuses = dict(con.execute("SELECT status, COUNT(*) FROM runs GROUP BY status").fetchall())
            errors = con.execute("SELECT error FROM runs WHERE status != 'ok'").fetchall()
        assert set(statuses) == {"ok"} and statuses["ok"] < 2 * 2 * KILL_RUNS, (statuses, errors)
        _end(cluster)
        cluster[:] = _dask_cluster(address, port)  # restarted where it was

    try:
        code, err = _signal_mid_run_then_resume(tmp_path, "dask", lambda pid: os.killpg(cluster[0].pid, signal.SIGKILL),
                                                extra=("--scheduler", address), before_resume=restart)
    finally:
        _end(cluster)
    assert code == 2, err
    # the reason is Dask's: scheduler-connection-lost, or the error of a result fetch cut off
    assert len(err.splitlines()) == 1, err
    [line] = err.splitlines()
    assert line.startswith(f"mtjo-bench: error: --executor dask: lost the Dask scheduler at {address} ("), err
    assert line.endswith("); every finished run is stored and the others are still pending. Restart the scheduler "
                         "(or give another --scheduler) and rerun the same command to resume"), err


def _specs(runs: int, iterations: int = 30):
    raw = {"name": "starts", "runs": runs, "seed": 1, "population": 10, "budget": {"iterations": iterations},
           "problem": {"name": "sphere", "params": {"dim": 3}},
           "algorithms": [{"label": "RS", "optimizer": "random_search"}]}
    return expand_runs(resolve_experiment(raw, host=HOST))


def _pools_that_cannot_start(monkeypatch, failing: int) -> list:
    """Make the first ``failing`` pools fail to start their second worker, as when the forkserver
    is killed after the first: the pool's own start call raises what the dead forkserver gives."""
    from mtjo_bench.framework import executors

    made = []
    real_pool = executors._pool

    def pool(ctx, n):
        p = real_pool(ctx, n)
        made.append(p)
        if len(made) <= failing:
            spawn, started = p._spawn_process, []

            def spawn_once():
                if started:
                    raise EOFError("unexpected EOF")
                started.append(True)
                spawn()

            p._spawn_process = spawn_once
        return p

    monkeypatch.setattr(executors, "_pool", pool)
    return made


@pytest.mark.slow  # 2-7 s of processes: out of the default run (3 minutes on 2 cores); .ci/run runs it
def test_a_pool_that_cannot_start_a_worker_is_replaced_and_no_run_is_blamed(monkeypatch):
    from mtjo_bench.framework import executors

    made = _pools_that_cannot_start(monkeypatch, failing=1)
    specs = _specs(runs=4)
    results = list(executors.ProcessExecutor(jobs=2).map(specs))
    assert len(made) == 2  # the broken pool, then a fresh one
    assert sorted(r.spec.run_index for r in results) == [0, 1, 2, 3]  # each run once
    assert all(r.status == "ok" for r in results), [r.error for r in results]
    serial = {r.spec.key: r.histories for r in executors.SerialExecutor(host=HOST).map(specs)}
    assert {r.spec.key: r.histories for r in results} == serial  # the same numbers as in one process


def test_workers_that_cannot_be_started_twice_in_a_row_stop_the_experiment_in_one_line(monkeypatch):
    from mtjo_bench.framework import executors
    from mtjo_bench.framework.errors import ExecutorError

    _pools_that_cannot_start(monkeypatch, failing=2)
    with pytest.raises(ExecutorError) as err:
        list(executors.ProcessExecutor(jobs=2).map(_specs(runs=4)))
    assert str(err.value) == ("--executor process: cannot start a worker process (EOFError: unexpected EOF); every "
                              "finished run is stored and the others are still pending. Rerun the same command to "
                              "resume, or use --executor serial")


def _record_isolated(monkeypatch) -> list:
    """The runs the process executor retries one at a time (as suspects of a break), as they come."""
    from mtjo_bench.framework import executors

    alone = []
    real_isolated = executors.ProcessExecutor._isolated

    def isolated(self, specs):
        alone.extend(specs)
        yield from real_isolated(self, specs)

    monkeypatch.setattr(executors.ProcessExecutor, "_isolated", isolated)
    return alone


def _run_0_dies_at_once(spec):
    """Stand-in for the worker's entry point: run 0 ends its worker at once, the others run."""
    if spec.run_index == 0:
        os._exit(1)
    return execute_run(spec, get_host())


def test_a_break_retries_alone_only_the_runs_in_flight_and_the_rest_go_on_in_a_full_pool(monkeypatch):
    """Runs are submitted ``jobs + 1`` at a time: a worker that dies makes at most that many
    suspects, and a run submitted after the death (the pool broke while submitting) is neither
    blamed nor lost."""
    from mtjo_bench.framework import executors

    ex, specs = _forked_pool(monkeypatch, _run_0_dies_at_once, runs=200)
    ex.jobs = 2
    alone = _record_isolated(monkeypatch)
    results = list(ex.map(specs))
    assert sorted(r.spec.run_index for r in results) == list(range(200))  # each run once
    assert [r.spec.run_index for r in results if r.status != "ok"] == [0]
    assert 0 in {s.run_index for s in alone} and len(alone) <= ex.jobs + 1, len(alone)


def _run_0_dies_and_run_1_first_ignores_sigterm(spec):
    """Stand-in for the worker's entry point: run 0 ends its worker at once; run 1, the first
    time (a marker file says when), ignores SIGTERM and sleeps long, then runs as usual."""
    if spec.run_index == 0:
        time.sleep(0.5)  # run 1 is under way, SIGTERM ignored, when this worker dies
        os._exit(1)
    marker = Path(os.environ["MTJO_TEST_MARKER"])
    if not marker.exists():
        marker.touch()
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        time.sleep(HANG_GUARD)
    return execute_run(spec, get_host())


@pytest.mark.slow  # 2-7 s of processes: out of the default run (3 minutes on 2 cores); .ci/run runs it
def test_a_broken_pool_kills_a_worker_that_ignores_sigterm_instead_of_waiting_for_it(tmp_path, monkeypatch):
    """The pool ends its other workers with SIGTERM when one dies, and joins them: a plugin that
    ignores SIGTERM would hold the experiment until its run ends."""
    import threading

    monkeypatch.setenv("MTJO_TEST_MARKER", str(tmp_path / "ignored-once"))
    ex, specs = _forked_pool(monkeypatch, _run_0_dies_and_run_1_first_ignores_sigterm, runs=2)
    ex.jobs = 2
    results = []
    consumer = threading.Thread(target=lambda: results.extend(ex.map(specs)), daemon=True)
    consumer.start()
    consumer.join(120.0)  # a hang guard, not a speed check: this takes about 6 s (5 s of grace)
    assert not consumer.is_alive(), "the broken pool waited for a worker that ignores SIGTERM"
    assert sorted((r.spec.run_index, r.status) for r in results) == [(0, "failed"), (1, "ok")]


def _sleeps_unless_run_0(spec):
    """Stand-in for the worker's entry point: run 0 returns at once, the others sleep long."""
    if spec.run_index == 0:
        return execute_run(spec, get_host())
    time.sleep(120)
    return execute_run(spec, get_host())


def test_a_consumer_that_stops_early_ends_the_runs_in_flight_instead_of_awaiting_them(monkeypatch):
    """A store error, or a Ctrl-C while the result is being stored, closes the executor's
    generator: the pool's workers are ended then, not after their runs (120 s here)."""
    from mtjo_bench.framework import executors

    pools = []
    real_pool = executors._pool
    monkeypatch.setattr(executors, "_pool", lambda ctx, n: pools.append(real_pool(ctx, n)) or pools[-1])
    ex, specs = _forked_pool(monkeypatch, _sleeps_unless_run_0, runs=3)
    ex.jobs = 3
    gen = ex.map(specs)
    assert next(gen).spec.run_index == 0
    workers = list(pools[0]._processes.values())
    gen.close()
    assert workers and all(w.exitcode == -signal.SIGTERM for w in workers), [w.exitcode for w in workers]


@pytest.mark.slow  # ten seconds of pools started and killed: with the long tests, in .ci/run
def test_a_forkserver_killed_mid_run_blames_no_run(monkeypatch):
    """The workers' forkserver reports their exits: when it dies, every worker counts as dead
    and the pool breaks.  No run is at fault: the runs go to a fresh pool (and forkserver)."""
    from multiprocessing import forkserver

    from mtjo_bench.framework import executors

    pools = []
    real_pool = executors._pool
    monkeypatch.setattr(executors, "_pool", lambda ctx, n: pools.append(real_pool(ctx, n)) or pools[-1])
    alone = _record_isolated(monkeypatch)
    specs = _specs(runs=2, iterations=60_000)  # a few seconds each
    ex = executors.ProcessExecutor(jobs=2)  # the real forkserver
    results = []

    def kill_the_forkserver():
        deadline = time.monotonic() + HANG_GUARD
        while not (pools and pools[0]._processes and len(pools[0]._processes) == 2):
            assert time.monotonic() < deadline
            time.sleep(0.01)
        time.sleep(0.5)  # both runs under way
        os.kill(forkserver._forkserver._forkserver_pid, signal.SIGKILL)

    import threading
    killer = threading.Thread(target=kill_the_forkserver, daemon=True)
    killer.start()
    results = list(ex.map(specs))
    killer.join()
    assert len(pools) >= 2 and not alone  # a fresh pool, nobody retried as a suspect
    assert sorted(r.spec.run_index for r in results) == [0, 1] and all(r.status == "ok" for r in results)


@pytest.mark.slow  # 2-7 s of processes: out of the default run (3 minutes on 2 cores); .ci/run runs it
def test_an_interrupted_pool_ends_its_workers_instead_of_waiting_for_their_runs(monkeypatch):
    from mtjo_bench.framework import executors

    raw = {"name": "endless", "runs": 2, "seed": 1, "population": 10, "budget": {"iterations": 10_000_000},
           "problem": {"name": "sphere", "params": {"dim": 3}},
           "algorithms": [{"label": "RS", "optimizer": "random_search"}]}
    specs = expand_runs(resolve_experiment(raw, host=HOST))
    stopped = []

    def stop(pool):
        stopped.extend(pool._processes.values())
        real_stop(pool)

    real_stop = executors._stop_workers
    monkeypatch.setattr(executors, "_stop_workers", stop)
    previous = signal.signal(signal.SIGALRM, lambda *a: (_ for _ in ()).throw(KeyboardInterrupt()))
    try:
        signal.setitimer(signal.ITIMER_REAL, 3.0)  # Ctrl-C (or SIGTERM) while both runs are in flight
        with pytest.raises(KeyboardInterrupt):
            list(executors.ProcessExecutor(jobs=2).map(specs))
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    assert len(stopped) == 2
    for proc in stopped:  # ended by the executor, not left to finish a 10-million-iteration run
        proc.join(timeout=HANG_GUARD)
        assert proc.exitcode == -signal.SIGTERM


def _write_half_a_result() -> None:
    """In a pool worker: write the length header of a 1 MiB result and a few bytes of its
    body into the pool's result pipe (found in the frame of the pool's worker loop)."""
    import struct
    frame = sys._getframe()
    while "result_queue" not in frame.f_locals:
        frame = frame.f_back
    os.write(frame.f_locals["result_queue"]._writer.fileno(), struct.pack("!i", 1 << 20) + b"part of a result")


def _forked_pool(monkeypatch, stand_in, runs: int):
    """A one-worker process executor whose workers fork from this process and run
    ``stand_in`` in place of the worker entry point, and the specs of ``runs`` runs."""
    import multiprocessing as mp

    from mtjo_bench.framework import executors

    monkeypatch.setattr(executors, "execute_in_worker", stand_in)
    raw = {"name": "cut", "runs": runs, "seed": 1, "population": 10, "budget": {"iterations": 10},
           "problem": {"name": "sphere", "params": {"dim": 3}},
           "algorithms": [{"label": "RS", "optimizer": "random_search"}]}
    ex = executors.ProcessExecutor(jobs=1)
    ex._ctx = mp.get_context("fork")
    return ex, expand_runs(resolve_experiment(raw, host=HOST))


def _half_sent_result(spec):
    """Stand-in for the worker's entry point: write the length header of a result and part
    of its body into the pool's result pipe, then never finish, like a worker ended between
    the two writes of a large result."""
    _write_half_a_result()
    Path(os.environ["MTJO_TEST_MARKER"]).touch()
    time.sleep(HANG_GUARD)


def _dies_mid_result(spec):
    """Stand-in for the worker's entry point: run 0 ends its worker between the header and
    the body of its result (as the OOM killer can), the others run as usual."""
    if spec.run_index != 0:
        return execute_run(spec, get_host())
    _write_half_a_result()
    os._exit(1)


def test_a_worker_that_dies_mid_result_fails_its_run_and_the_others_go_on(monkeypatch):
    """Without a check of its own, the pool never learns of this death: its reader waits
    for the rest of the result, and the experiment hangs."""
    import threading

    from mtjo_bench.framework import executors

    monkeypatch.setattr(executors, "_STUCK_AFTER", 0.5)
    monkeypatch.setattr(executors, "_POLL", 0.1)
    ex, specs = _forked_pool(monkeypatch, _dies_mid_result, runs=3)
    results = []
    consumer = threading.Thread(target=lambda: results.extend(ex.map(specs)), daemon=True)
    consumer.start()
    consumer.join(120.0)  # a hang guard, not a speed check: this takes about a second
    assert not consumer.is_alive(), "the pool never noticed the worker that died mid-result"
    by_index = {r.spec.run_index: r for r in results}
    assert sorted(by_index) == [0, 1, 2] and len(results) == 3
    assert by_index[0].status == "failed" and "worker process died" in by_index[0].error
    assert by_index[1].status == by_index[2].status == "ok"


def _dies_mid_result_leaving_a_fork(spec):
    """Like :func:`_dies_mid_result`, but first forks a child (a plugin's helper forked without
    exec) that inherits the pool's result pipe and outlives the worker."""
    if spec.run_index != 0:
        return execute_run(spec, get_host())
    if os.fork() == 0:
        time.sleep(HANG_GUARD)
        os._exit(0)
    _write_half_a_result()
    os._exit(1)


@pytest.mark.slow  # 2-7 s of processes: out of the default run (3 minutes on 2 cores); .ci/run runs it
def test_a_process_left_holding_the_result_pipe_is_ended_so_the_pool_can_break(monkeypatch):
    import threading

    from mtjo_bench.framework import executors

    monkeypatch.setattr(executors, "_STUCK_AFTER", 0.5)
    monkeypatch.setattr(executors, "_POLL", 0.1)
    ex, specs = _forked_pool(monkeypatch, _dies_mid_result_leaving_a_fork, runs=2)
    # the forkserver's workers, as in a real run: a forked worker's death cannot be seen at all while
    # the child holds its sentinel too (the forkserver reports its workers' exits itself); the worker
    # imports the stand-in from this module
    ex._ctx = executors.worker_context()
    results = []
    consumer = threading.Thread(target=lambda: results.extend(ex.map(specs)), daemon=True)
    consumer.start()
    consumer.join(120.0)  # a hang guard, not a speed check: this takes a few seconds
    assert not consumer.is_alive(), "the pool waited for a pipe that the worker's child held open"
    assert sorted((r.spec.run_index, r.status) for r in results) == [(0, "failed"), (1, "ok")]


def test_an_interrupted_pool_whose_worker_was_cut_off_mid_result_still_shuts_down(tmp_path, monkeypatch):
    """SIGTERM can end a worker between the header and the body of its result: the pool's
    reader then waits for bytes that never come, and a plain shutdown waits for it forever
    (the CLI hung at exit after SIGTERM)."""
    import threading

    from mtjo_bench.framework import executors

    marker = tmp_path / "half-sent"
    monkeypatch.setenv("MTJO_TEST_MARKER", str(marker))
    pools = []
    real_pool = executors._pool
    monkeypatch.setattr(executors, "_pool", lambda ctx, n: pools.append(real_pool(ctx, n)) or pools[-1])
    ex, specs = _forked_pool(monkeypatch, _half_sent_result, runs=1)
    returned = threading.Event()
    hung, workers = [], []

    def interrupt_then_watch():
        deadline = time.monotonic() + HANG_GUARD
        while not marker.exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.5)  # the pool's reader is now blocked inside the half-sent result
        workers.extend(pools[0]._processes.values())
        signal.setitimer(signal.ITIMER_REAL, 0.01)  # Ctrl-C, delivered to the main thread
        if not returned.wait(120.0):  # a hang guard, not a speed check: shutting down takes < 1 s
            hung.append(True)
            pools[0]._result_queue._writer.close()  # release the hang so that the test can fail

    previous = signal.signal(signal.SIGALRM, lambda *a: (_ for _ in ()).throw(KeyboardInterrupt()))
    watcher = threading.Thread(target=interrupt_then_watch, daemon=True)
    try:
        watcher.start()
        with pytest.raises(KeyboardInterrupt):
            list(ex.map(specs))
        returned.set()
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
        returned.set()
        watcher.join()
    assert not hung, "the interrupted pool could not shut down: its reader waits for the rest of a result"
    assert len(workers) == 1 and workers[0].exitcode == -signal.SIGTERM  # ended, not awaited


# ---------------------------------------------------------------- a worker that dies
CRASH_MODULE = '''
"""Test plugin: random sampling that can end its own process."""
from __future__ import annotations
import os
from pydantic import Field
from mtjo_bench.framework.hookspec import hookimpl
from mtjo_bench.framework.optimizer import Optimizer, OptimizerParams


class CrashParams(OptimizerParams):
    die: bool = Field(False, description="end the process with os._exit(1) at the first step")


class Crash(Optimizer):
    """Uniform random sampling; with die = true it kills the process running it."""

    name = "crash_test"
    Params = CrashParams

    def step(self, state, ctx):
        if self.params.die:
            os._exit(1)
        return state.lower + state.rng.random(state.X.shape) * state.span


@hookimpl
def mtjo_register_optimizers(registry):
    registry.add(Crash)
'''


@pytest.fixture
def crash_plugin_env(tmp_path) -> dict[str, str]:
    """Environment in which a real distribution ``mtjo-crashtest`` provides entry point
    ``crashtest`` in group ``mtjo_bench``.

    The distribution is laid out as an installer lays it out (module plus
    ``*.dist-info`` with METADATA, entry_points.txt, RECORD) in a throwaway site
    folder under tmp_path that is put on PYTHONPATH: the CLI, its process-pool
    workers and Dask workers discover it through importlib.metadata like any
    installed plugin, and the Python environment is never modified, so there is nothing to
    uninstall (pip cannot build it offline here: no ``wheel`` package).
    """
    site = tmp_path / "site"
    info = site / "mtjo_crashtest-0.1.dist-info"
    info.mkdir(parents=True)
    (site / "mtjo_crashtest.py").write_text(CRASH_MODULE)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: mtjo-crashtest\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[mtjo_bench]\ncrashtest = mtjo_crashtest\n")
    (info / "RECORD").write_text("mtjo_crashtest.py,,\nmtjo_crashtest-0.1.dist-info/METADATA,,\n"
                                 "mtjo_crashtest-0.1.dist-info/entry_points.txt,,\n"
                                 "mtjo_crashtest-0.1.dist-info/RECORD,,\n")
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(site), *filter(None, [env.get("PYTHONPATH")])])
    return env


CRASH_ALGOS = """
[[algorithms]]
label = "RS"
optimizer = "random_search"

[[algorithms]]
label = "alive"
optimizer = "crash_test"

[[algorithms]]
label = "dies"
optimizer = "crash_test"
params = { die = true }
"""


def _check_dying_worker(tmp_path: Path, env: dict[str, str], executor: str, runs: int, *extra: str) -> str:
    cfg = write_config(tmp_path / "crash.toml", runs=runs, iterations=10, algorithms=CRASH_ALGOS)
    out = tmp_path / f"out-{executor}"
    res = subprocess.run(run_cmd(cfg, out, executor, *extra), capture_output=True, text=True,
                         env=env, timeout=HANG_GUARD)
    assert res.returncode == 1, res.stderr  # 1 = some runs failed, not a crash of the CLI
    assert "Traceback" not in res.stderr
    with ResultStore(out, create=False) as store:
        runs_frame = store.run_details()
    status = runs_frame.groupby("label")["status"].agg(lambda s: sorted(set(s)))
    assert status.to_dict() == {"RS": ["ok"], "alive": ["ok"], "dies": ["failed"]}
    assert len(runs_frame) == 3 * runs
    errors = runs_frame.loc[runs_frame.label == "dies", "error"]
    assert errors.str.contains("worker process died while executing this run").all(), errors.tolist()
    assert integrity(out / DB_NAME) == "ok"
    with ResultStore(out, create=False) as store:  # what it spent is unknown: no count, not 0
        dead = store.runs_frame().query("label == 'dies'")
    assert dead["iterations"].isna().all() and dead["total_evaluations"].isna().all(), dead
    return errors.iloc[0]


def test_crash_plugin_is_found_through_its_entry_point(tmp_path, crash_plugin_env):
    res = cli("list", "--width", "200", env=crash_plugin_env)
    assert res.returncode == 0, res.stderr
    line = next(x for x in res.stdout.splitlines() if "crash_test" in x)
    assert "mtjo-crashtest 0.1" in line and "crashtest" in line


@pytest.mark.slow
def test_worker_process_dying_fails_only_its_run(tmp_path, crash_plugin_env):
    _check_dying_worker(tmp_path, crash_plugin_env, "process", 1 if QUICK else 2, "--jobs", "2")


@pytest.mark.slow
def test_dask_worker_dying_fails_only_its_run(tmp_path, crash_plugin_env):
    pytest.importorskip("distributed")
    # Dask's default retries a task on 3 more workers; quick mode gives up at the first death
    allowed = 0 if QUICK else 3
    env = {**crash_plugin_env, "DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": str(allowed)}
    err = _check_dying_worker(tmp_path, env, "dask", 1 if QUICK else 2, "--jobs", "2")
    killed = f"{allowed + 1} worker{'s' if allowed + 1 != 1 else ''}"  # "1 worker", "4 workers"
    assert f"Dask gave the task up after it killed {killed}, last " in err
    # every given-up task is tried once more (a run that only shared a dying worker then finishes: the
    # test's innocent runs were stored failed about 1 time in 10 before); the crashing one dies again
    assert err.endswith(", and again when tried once more)"), err


# ---------------------------------------------------------------- read-only output
def _make_read_only(path: Path) -> str:
    """Make ``path`` unwritable for this process by a real mechanism; return its name."""
    if not IS_ROOT:
        path.chmod(0o555 if path.is_dir() else 0o444)
        return "chmod"
    if shutil.which("chattr") is None:
        pytest.skip("running as root (chmod does not bind) and chattr is not available")
    res = subprocess.run(["chattr", "+i", str(path)], capture_output=True, text=True)
    if res.returncode != 0:
        pytest.skip(f"running as root and the file system refuses chattr +i: {res.stderr.strip()}")
    return "chattr"


def _undo_read_only(path: Path, how: str) -> None:
    if how == "chattr":
        subprocess.run(["chattr", "-i", str(path)], check=True)
    else:
        path.chmod(0o755 if path.is_dir() else 0o644)


@pytest.mark.parametrize("target", ["folder", "database"])
def test_read_only_output_gives_clear_error_and_keeps_data(tmp_path, target):
    out = tmp_path / "out"
    db = out / DB_NAME
    populate(write_config(tmp_path / "a.toml", runs=2), out)
    before, digest = snapshot(db), sha(db)
    bigger = write_config(tmp_path / "b.toml", runs=4)  # same runs 0-1, two more to store
    victim = out if target == "folder" else db
    how = _make_read_only(victim)
    try:
        res = cli_here(*run_cmd(bigger, out)[3:])
        assert sha(db) == digest
        assert sorted(p.name for p in out.iterdir()) == [DB_NAME]
    finally:
        _undo_read_only(victim, how)
    assert res.returncode == 2, (res.stdout, res.stderr)
    assert "Traceback" not in res.stderr
    assert "not writable" in res.stderr and str(victim) in res.stderr
    assert snapshot(db) == before and integrity(db) == "ok"


def test_output_path_below_a_regular_file_gives_clear_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    res = cli_here(*run_cmd(write_config(tmp_path / "a.toml"), blocker / "out")[3:])
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert f"cannot create output folder {blocker / 'out'}" in res.stderr
    assert blocker.read_text() == "not a folder"


# ---------------------------------------------------------------- full disk
def _mount_tmpfs(where: Path, size: str) -> bool:
    if not IS_ROOT or shutil.which("mount") is None:
        return False
    where.mkdir()
    res = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)],
                         capture_output=True, text=True)
    return res.returncode == 0


@pytest.fixture
def small_disk(tmp_path):
    """A 512 KiB tmpfs (root only): a real 'No space left on device'."""
    where = tmp_path / "disk"
    if not _mount_tmpfs(where, "512k"):
        pytest.skip("cannot mount a tmpfs here (needs root and mount permission); "
                    "test_store_full_database_keeps_stored_runs covers SQLITE_FULL without it")
    yield where
    subprocess.run(["umount", str(where)], check=True)


@pytest.mark.slow  # two CLI runs against a real tmpfs; the SQLITE_FULL test below covers the same path
def test_full_disk_gives_clear_error_and_resumes_after_freeing_space(tmp_path, small_disk):
    out = small_disk / "out"
    db = out / DB_NAME
    iters = 300  # ~10 KB of history per run: 2 x 2 runs fit, 2 x 30 do not
    populate(write_config(tmp_path / "a.toml", runs=2, iterations=iters, population=5), out)
    before = snapshot(db)
    big = write_config(tmp_path / "b.toml", runs=30, iterations=iters, population=5)
    res = subprocess.run(run_cmd(big, out), capture_output=True, text=True, timeout=HANG_GUARD)
    assert res.returncode == 2, (res.stdout, res.stderr)
    assert "Traceback" not in res.stderr
    msg = res.stderr.strip()
    assert msg.startswith(f"mtjo-bench: error: {db}") and "full" in msg and "rerun the same command" in msg
    assert len(msg.splitlines()) == 1
    assert integrity(db) == "ok"
    after = snapshot(db)
    assert set(before) <= set(after)  # nothing stored before was lost or changed
    stored = len({r[0] for r in after})
    assert 4 < stored < 60  # it stopped in the middle of the experiment

    subprocess.run(["mount", "-o", "remount,size=32m", str(small_disk)], check=True)
    res = subprocess.run(run_cmd(big, out), capture_output=True, text=True, timeout=HANG_GUARD)
    assert res.returncode == 0, res.stderr
    assert f"{stored} already stored" in res.stdout
    counts = per_key_counts(db)
    assert len(counts) == 60 and set(counts.values()) == {1}
    assert integrity(db) == "ok"


def test_store_full_database_keeps_stored_runs(tmp_path):
    """SQLITE_FULL through PRAGMA max_page_count: works without root."""
    exp = resolve_experiment({"name": "full", "runs": 8, "seed": 3, "population": 10,
                              "budget": {"iterations": 200},
                              "problem": {"name": "sphere", "params": {"dim": 5}},
                              "algorithms": [{"label": "RS", "optimizer": "random_search"}]},
                             source="<test>", host=HOST)
    results = [execute_run(s, HOST) for s in expand_runs(exp)]
    with ResultStore(tmp_path) as store:
        for r in results[:2]:
            store.write(r)
        before = snapshot(store.path)
        pages = store.conn.execute("PRAGMA page_count").fetchone()[0]
        store.conn.execute(f"PRAGMA max_page_count = {pages + 2}")
        with pytest.raises(StoreError, match=r"database or disk is full.*rerun the same command") as e:
            for r in results[2:]:
                store.write(r)
        assert str(store.path) in str(e.value)
    assert set(before) <= set(snapshot(tmp_path / DB_NAME))
    assert integrity(tmp_path / DB_NAME) == "ok"
    with ResultStore(tmp_path) as store:  # space again (the limit is per connection): resume
        for r in results:
            store.write(r)
        assert store.count_runs() == {"ok": 8}


# ---------------------------------------------------------------- foreign databases
def _foreign(path: Path, kind: str) -> None:
    path.parent.mkdir(parents=True)
    if kind == "schema":
        with ResultStore(path.parent):
            pass
        con = sqlite3.connect(path)
        with con:
            con.execute("UPDATE meta SET value='99' WHERE key='schema_version'")
        con.close()
    elif kind == "sqlite":
        con = sqlite3.connect(path)
        with con:
            con.execute("CREATE TABLE customers (id INTEGER PRIMARY KEY, name TEXT)")
            con.execute("INSERT INTO customers VALUES (1, 'ada')")
        con.close()
    else:
        path.write_bytes(b"just some text, not a database\n" * 40)


@pytest.mark.parametrize("kind, fix, command", [
    ("schema", "schema version '99'", "run"),
    ("sqlite", "not written by mtjo-bench", "run"),
    ("text", "Point --out at an empty folder", "run"),
    ("text", "Give a results folder written by mtjo-bench", "show"),  # show has no --out to point
    ("schema", "schema version '99'", "report"),
    ("sqlite", "not written by mtjo-bench", "export"),
])
def test_foreign_database_is_refused_and_left_unchanged(tmp_path, kind, fix, command):
    out = tmp_path / "out"
    db = out / DB_NAME
    _foreign(db, kind)
    digest, files = sha(db), sorted(p.name for p in out.iterdir())
    args = run_cmd(write_config(tmp_path / "a.toml"), out)[3:] if command == "run" else [command, str(out)]
    res = cli_here(*args)
    assert res.returncode == 2, (res.stdout, res.stderr)
    assert "Traceback" not in res.stderr
    assert str(db) in res.stderr and fix in res.stderr
    assert ("new --out folder" in res.stderr) or ("empty folder" in res.stderr)
    assert sha(db) == digest
    assert sorted(p.name for p in out.iterdir()) == files


def test_a_full_or_failing_disk_is_not_called_a_foreign_file():
    import sqlite3

    from mtjo_bench.framework.errors import StoreError
    from mtjo_bench.framework.store import ResultStore

    class Failing:
        def __init__(self, error):
            self.error = error

        def execute(self, *a):
            raise self.error

    store = ResultStore.__new__(ResultStore)  # only what _inspect reads
    store.path, store.create = "out/results.sqlite", True
    for error, says in ((sqlite3.OperationalError("disk I/O error"), "the disk may be full or failing. Free space"),
                        (sqlite3.DatabaseError("file is not a database"), "not a readable SQLite database")):
        store.conn = Failing(error)
        with pytest.raises(StoreError) as info:
            store._inspect()
        assert says in str(info.value) and "the file was not modified" in str(info.value), str(info.value)
