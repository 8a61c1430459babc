"""The Dask executor, and bit-identical results across serial, process pool and Dask."""

from __future__ import annotations

import dataclasses
import os
import sys

import pandas as pd
import pytest

from mtjo_bench.framework.config import load_experiment
from mtjo_bench.framework.errors import ConfigError
from mtjo_bench.framework.executors import ProcessExecutor, SerialExecutor, make_executor
from mtjo_bench.framework.experiment import run_experiment
from mtjo_bench.framework.store import ResultStore
from mtjo_bench.framework.registry import get_host

HOST = get_host()

QUICK = os.environ.get("MTJO_QUICK", "") == "1"
KEY = ["label", "problem", "run"]


def _stored(folder) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    with ResultStore(folder, create=False) as store:
        runs = store.runs_frame()[KEY + ["agent", "status", "fitness", "violation", "evaluations",
                                         "total_evaluations", "iterations"]]
        hist = store.history_frame()[KEY + ["agent", "iteration", "evaluations", "best_fitness",
                                            "best_violation"]]
        det = store.run_details()
    det["best_x"] = det["agents"].map(lambda agents: [a["best_x"] for a in agents])
    det["strategy_stats"] = det["agents"].map(lambda agents: [a["strategy_stats"] for a in agents])
    det = det[KEY + ["best_x", "strategy_stats", "summary"]]
    return (runs.sort_values(KEY + ["agent"]).reset_index(drop=True),
            hist.sort_values(KEY + ["agent", "iteration"]).reset_index(drop=True),
            det.sort_values(KEY).reset_index(drop=True), hist)


@pytest.mark.slow
def test_serial_process_and_dask_store_bit_identical_results(root, tmp_path):
    pytest.importorskip("distributed")
    from mtjo_bench.framework.dask_executor import DaskExecutor

    exp = load_experiment(root / "scenarios" / "quick.toml", host=HOST)
    exp = dataclasses.replace(exp, runs=2 if QUICK else 3,
                              problems=exp.problems[:1] if QUICK else exp.problems)
    executors = {"serial": SerialExecutor(host=HOST), "process": ProcessExecutor(jobs=2),
                 "dask": DaskExecutor(jobs=2)}
    frames = {}
    for name, ex in executors.items():
        summary = run_experiment(exp, tmp_path / name, executor=ex)
        assert summary.ok == summary.total == len(exp.problems) * len(exp.variants) * exp.runs
        frames[name] = _stored(tmp_path / name)
    ref_runs, ref_hist, ref_det, ref_raw = frames["serial"]
    assert len(ref_hist) == summary.total * (exp.budget.iterations + 1)
    for name in ("process", "dask"):
        runs, hist, det, raw = frames[name]
        # in the same order too, whatever order the runs finished in (what export writes)
        pd.testing.assert_frame_equal(raw.reset_index(drop=True), ref_raw.reset_index(drop=True), check_exact=True)
        # exact equality: check_exact and no tolerance, NaN only where NaN
        pd.testing.assert_frame_equal(runs, ref_runs, check_exact=True)
        pd.testing.assert_frame_equal(hist, ref_hist, check_exact=True)
        assert det[KEY].equals(ref_det[KEY])
        assert det["best_x"].tolist() == ref_det["best_x"].tolist()
        assert det["strategy_stats"].tolist() == ref_det["strategy_stats"].tolist()
        assert det["summary"].tolist() == ref_det["summary"].tolist()

    # executors closed their workers; a rerun under Dask skips everything and
    # starts no cluster at all
    assert executors["dask"]._client is None and executors["dask"]._cluster is None
    again = DaskExecutor(jobs=2)
    rerun = run_experiment(exp, tmp_path / "dask", executor=again)
    assert (rerun.ok, rerun.skipped) == (0, summary.total) and again._cluster is None
    with ResultStore(tmp_path / "dask", create=False) as store:
        assert store.count_runs() == {"ok": summary.total}


def test_missing_dask_gives_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    with pytest.raises(ConfigError, match=r"--executor dask needs dask.distributed.*pip install 'mtjo-bench\[dask\]'"):
        make_executor("dask", host=HOST, jobs=2)


def test_unreachable_scheduler_gives_clear_error():
    pytest.importorskip("distributed")
    from mtjo_bench.framework.dask_executor import DaskExecutor

    ex = DaskExecutor(scheduler="tcp://127.0.0.1:9", connect_timeout=1.0)  # discard port: nothing listens
    with pytest.raises(ConfigError, match=r"--scheduler tcp://127.0.0.1:9: cannot connect"):
        ex._connect()
    ex.close()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads the signal mask from /proc")
def test_processes_the_local_cluster_starts_never_receive_a_terminals_ctrl_c():
    """Threads started while the local cluster starts, and the processes they start, keep
    SIGINT blocked, even after one of them starts multiprocessing's resource tracker (which
    unblocks SIGINT in the thread that starts it); the main thread gets its mask back."""
    import subprocess

    code = """if True:
        import signal, subprocess, threading
        from multiprocessing import resource_tracker
        from mtjo_bench.framework.dask_executor import _sigint_held

        def child_blocks_sigint():
            status = subprocess.run(["cat", "/proc/self/status"], capture_output=True, text=True).stdout
            mask = int([l for l in status.splitlines() if l.startswith("SigBlk")][0].split()[1], 16)
            return bool(mask & (1 << (signal.SIGINT - 1)))

        seen = []
        def cluster_thread():  # what the cluster's event-loop thread does: start the tracker, then workers
            resource_tracker.ensure_running()
            seen.append(child_blocks_sigint())

        with _sigint_held():
            t = threading.Thread(target=cluster_thread)
            t.start()
            t.join()
        print(seen[0], signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, set()))
    """
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["True", "False"]


@pytest.mark.parametrize("status, lost", [("error", False), ("finished", True), ("lost", True)])
def test_an_oserror_is_the_runs_failure_only_when_its_task_raised_it(status, lost, monkeypatch):
    """A task that raised (``FileNotFoundError`` in a plugin, say) is that run's failure; the
    same error from fetching a result (the connection went) is the lost scheduler."""
    pytest.importorskip("distributed")
    from mtjo_bench.framework.dask_executor import DaskExecutor
    from mtjo_bench.framework.errors import ExecutorError
    from mtjo_bench.framework.runs import expand_runs
    from mtjo_bench.framework.config import resolve_experiment

    class Future:
        def __init__(self):
            self.status = status

        def result(self):
            raise FileNotFoundError(2, "No such file or directory", "/gone")

    raw = {"name": "e", "runs": 1, "seed": 1, "population": 4, "budget": {"iterations": 2},
           "problem": {"name": "sphere", "params": {"dim": 2}}, "algorithms": [{"label": "RS", "optimizer": "random_search"}]}
    spec = expand_runs(resolve_experiment(raw, host=HOST))[0]
    ex = DaskExecutor(jobs=1)
    import logging
    for name in ("distributed.client", "distributed.utils"):  # a lost scheduler quietens them: undone after
        monkeypatch.setattr(logging.getLogger(name), "level", logging.getLogger(name).level)
    if lost:
        with pytest.raises(ExecutorError, match="lost the Dask scheduler of the local cluster"):
            ex._result(Future(), spec)
    else:
        res = ex._result(Future(), spec)
        assert res.status == "failed" and "FileNotFoundError" in res.error

