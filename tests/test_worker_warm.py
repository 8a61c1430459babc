"""Local pool workers start warm: forked from a process that discovered the plugins and loaded the kernel."""

from __future__ import annotations

import multiprocessing

import pytest

from mtjo_bench.framework.executors import ProcessExecutor, worker_context

import _probe

KERNEL = "mtjo_bench.plugins.problems.offshore.kernel"


@pytest.mark.skipif("forkserver" not in multiprocessing.get_all_start_methods(), reason="no forkserver here")
def test_pool_workers_have_the_host_and_the_compiled_kernel_before_their_first_run():
    ctx = worker_context()
    assert ctx.get_start_method() == "forkserver"
    assert ProcessExecutor(jobs=1)._ctx.get_start_method() == "forkserver"
    with ctx.Pool(1) as pool:
        state = pool.apply(_probe.loaded, ([KERNEL, "numba"],))
    assert state == {KERNEL: True, "numba": True, "host": True}


def test_a_spawned_worker_starts_cold_for_comparison():
    # the same probe in a spawned process: nothing is loaded until a run asks for it,
    # which shows that the probe can tell a warm worker from a cold one
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        state = pool.apply(_probe.loaded, ([KERNEL, "numba"],))
    assert state == {KERNEL: False, "numba": False, "host": False}


def test_a_failing_warm_up_hook_is_a_warning_not_a_stop(capsys):
    from mtjo_bench.framework.hookspec import hookimpl
    from mtjo_bench.framework.registry import build_host

    class Broken:
        @hookimpl
        def mtjo_warm_up(self):
            raise RuntimeError("no compiler here")

    build_host(entry_points=False, plugins=[Broken()]).warm_up()
    err = capsys.readouterr().err
    assert "warning: warming up the plugins failed (RuntimeError: no compiler here); the first run starts cold" in err


def test_the_serial_executor_warms_its_own_host_only(monkeypatch):
    # a host built directly (library use, an uninstalled checkout): the entry-point host is never built
    from mtjo_bench.framework import registry
    from mtjo_bench.framework.executors import SerialExecutor

    def refuse():
        raise AssertionError("the entry-point host was built")

    monkeypatch.setattr(registry, "get_host", refuse)
    seen = []

    class Host:
        def warm_up(self, problems=None):
            seen.append(problems)

    def spec(problem):
        from types import SimpleNamespace

        return SimpleNamespace(config=SimpleNamespace(problem=SimpleNamespace(name=problem)))

    assert list(SerialExecutor(host=Host()).map([])) == [] and seen == []  # nothing to run: nothing warmed
    monkeypatch.setattr("mtjo_bench.framework.executors.execute_run", lambda s, host: s.config.problem.name)
    ran = list(SerialExecutor(host=Host()).map([spec("a"), spec("a"), spec("b")]))
    assert ran == ["a", "a", "b"] and seen == [["a"], ["b"]]  # each problem warmed before its first run


def test_the_serial_executor_warms_the_plugins_once_before_its_first_run(tmp_path):
    # as a pool worker starts warm, the first serial run's wall time is not the kernel's loading
    from mtjo_bench.framework.config import resolve_experiment
    from mtjo_bench.framework.executors import SerialExecutor
    from mtjo_bench.framework.experiment import run_experiment
    from mtjo_bench.framework.hookspec import hookimpl
    from mtjo_bench.framework.optimizer import Optimizer
    from mtjo_bench.framework.registry import build_host

    from conftest import small_experiment

    seen = []

    class Recorder(Optimizer):
        name = "recorder"

        def setup(self, state, ctx):
            seen.append("run")

        def step(self, state, ctx):
            return state.X

    class Plugin:
        @hookimpl
        def mtjo_warm_up(self, problems):
            seen.append(f"warm {problems}")

        @hookimpl
        def mtjo_register_optimizers(self, registry):
            registry.add(Recorder)

    host = build_host(plugins=[Plugin()])
    raw = small_experiment(runs=3)
    raw["algorithms"] = [{"label": "R", "optimizer": "recorder"}]
    run_experiment(resolve_experiment(raw, host=host), tmp_path, executor=SerialExecutor(host=host))
    assert seen == ["warm ['sphere']", "run", "run", "run"]  # once, for the problem the runs are of


@pytest.mark.skipif("forkserver" not in multiprocessing.get_all_start_methods(), reason="no forkserver here")
def test_a_warm_worker_runs_the_parallel_kernel_loop():
    # the fork server builds a problem; had that started numba's (GNU OpenMP) thread pool,
    # OpenMP would kill a forked worker at its first parallel loop ("fork() called from
    # a process already using GNU OpenMP"), as it did to 799 runs of mutation-heavy MTJO
    from mtjo_bench.plugins.problems.offshore.kernel import PARALLEL_MIN_ROWS

    from concurrent.futures import ProcessPoolExecutor

    rows = PARALLEL_MIN_ROWS + 44
    with ProcessPoolExecutor(1, mp_context=worker_context()) as pool:  # a killed worker raises here
        in_worker = pool.submit(_probe.parallel_rows, rows).result()
    assert in_worker == _probe.parallel_rows(rows)


def test_a_pool_worker_ignores_ctrl_c_but_a_program_it_starts_does_not():
    from mtjo_bench.framework.executors import _exit_with_parent

    with multiprocessing.get_context("spawn").Pool(1, initializer=_exit_with_parent) as pool:
        took, code = pool.apply(_probe.child_on_sigint)
    # the worker goes on (its parent stops it); a solver it started still ends on Ctrl-C (SIG_IGN was inherited)
    assert took is False and code is not None and code != 0, (took, code)


def test_the_offshore_plugin_warms_its_kernel_only_for_its_problem(monkeypatch):
    from mtjo_bench.plugins import problems
    from mtjo_bench.plugins.problems.offshore import problem as offshore

    calls = []
    monkeypatch.setattr(offshore, "warm_kernel", lambda: calls.append(1))
    problems.mtjo_warm_up(["sphere", "bbob"])
    assert calls == []  # a BBOB experiment does not load numba
    problems.mtjo_warm_up(["offshore_uav"])
    problems.mtjo_warm_up(None)
    assert calls == [1, 1]
