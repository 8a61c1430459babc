"""Running experiments: store rows, resume without duplicates, failures isolated."""

from __future__ import annotations

import json
import sqlite3
import sys

import numpy as np
import pytest

from mtjo_bench.framework.config import resolve_experiment
from mtjo_bench.framework.executors import Executor, ProcessExecutor, SerialExecutor
from mtjo_bench.framework.experiment import run_experiment
from mtjo_bench.framework.hookspec import hookimpl
from mtjo_bench.framework.optimizer import Optimizer, OptimizerParams
from mtjo_bench.framework.runs import expand_runs
from mtjo_bench.framework.store import ResultStore

from conftest import small_experiment
from mtjo_bench.framework.registry import get_host

HOST = get_host()


class Interrupting(Executor):
    """Serial executor that is interrupted (like Ctrl-C) after ``after`` runs."""

    def __init__(self, after: int) -> None:
        self.after = after

    def map(self, specs):
        for i, res in enumerate(SerialExecutor(host=HOST).map(specs)):
            if i == self.after:
                raise KeyboardInterrupt
            yield res


def _keys(folder):
    with sqlite3.connect(folder / "results.sqlite") as c:
        return [r[0] for r in c.execute("SELECT key FROM runs")]


def test_resume_after_interruption_completes_without_duplicates(tmp_path):
    exp = resolve_experiment(small_experiment(runs=4), host=HOST)
    with pytest.raises(KeyboardInterrupt):
        run_experiment(exp, tmp_path, executor=Interrupting(after=3))
    assert len(_keys(tmp_path)) == 3
    summary = run_experiment(exp, tmp_path, executor=SerialExecutor(host=HOST))
    assert (summary.skipped, summary.ok, summary.failed) == (3, 5, 0)
    keys = _keys(tmp_path)
    assert len(keys) == len(set(keys)) == 8
    again = run_experiment(exp, tmp_path, executor=SerialExecutor(host=HOST))
    assert (again.skipped, again.ok) == (8, 0)
    # resumed results equal a clean run's
    clean = tmp_path / "clean"
    run_experiment(exp, clean, executor=SerialExecutor(host=HOST))
    a = ResultStore(tmp_path).runs_frame().sort_values(["label", "run"])["fitness"].to_numpy()
    b = ResultStore(clean).runs_frame().sort_values(["label", "run"])["fitness"].to_numpy()
    np.testing.assert_array_equal(a, b)


class _BoomParams(OptimizerParams):
    fail_on_first_iteration: bool = True


class Boom(Optimizer):
    """Raises on the run whose first sampled value is the largest (deterministic per seed)."""

    name = "boom"
    Params = _BoomParams

    def step(self, state, ctx):
        if state.memory.setdefault("calls", 0) == 0 and state.X[0, 0] > 0:
            raise RuntimeError("plugin exploded on purpose")
        state.memory["calls"] += 1
        return state.X + 0.0


class BoomPlugin:
    @hookimpl
    def mtjo_register_optimizers(self, registry):
        registry.add(Boom)


def _registering(*optimizers):
    """A plugin object registering ``optimizers``."""

    class Plugin:
        @hookimpl
        def mtjo_register_optimizers(self, registry):
            for cls in optimizers:
                registry.add(cls)

    return Plugin()


def test_failed_plugin_run_is_isolated_and_stored_with_traceback(tmp_path, host_with):
    host = host_with(BoomPlugin())
    raw = small_experiment(runs=6)
    raw["algorithms"].append({"label": "Boom", "optimizer": "boom"})
    exp = resolve_experiment(raw, host=host)
    summary = run_experiment(exp, tmp_path, executor=SerialExecutor(host=host))
    runs = ResultStore(tmp_path).runs_frame()
    failed = runs[runs["status"] == "failed"]
    assert summary.failed == len(failed) > 0
    assert set(failed["label"]) == {"Boom"}
    assert all("RuntimeError: plugin exploded on purpose" in e and "Traceback" in e for e in failed["error"])
    assert (runs[runs["label"] != "Boom"]["status"] == "ok").all()
    assert summary.ok + summary.failed == 18
    # a rerun retries failed runs in place (still one row per key) and skips the finished ones
    again = run_experiment(exp, tmp_path, executor=SerialExecutor(host=host))
    assert again.skipped == summary.ok and again.failed == summary.failed
    keys = _keys(tmp_path)
    assert len(keys) == len(set(keys)) == 18


def test_store_rows_and_history(tmp_path):
    exp = resolve_experiment(small_experiment(runs=2), host=HOST)
    run_experiment(exp, tmp_path, executor=SerialExecutor(host=HOST))
    store = ResultStore(tmp_path)
    runs = store.runs_frame()
    assert list(runs.columns[:6]) == ["experiment", "problem", "label", "position", "run", "key"]
    assert len(runs) == 4 and (runs["status"] == "ok").all() and runs["feasible"].all()
    hist = store.history_frame()
    assert set(hist["iteration"]) == set(range(6)) and len(hist) == 4 * 6
    det = store.run_details()
    cfg = det.iloc[0]["config"]
    assert cfg.algorithm.optimizer == "tjo" and det.iloc[0]["version"]
    with sqlite3.connect(tmp_path / "results.sqlite") as c:
        row = c.execute("SELECT seed_entropy, spawn_key, params_json, wall_time FROM runs LIMIT 1").fetchone()
    assert row[0] == "11" and json.loads(row[1]) in ([0], [1]) and json.loads(row[2])["seed"] == 11
    assert row[3] > 0


def test_frames_are_read_once_per_database_state_and_a_write_reads_afresh(tmp_path):
    """A report's reporters share one read; a write (by this store or another process) is seen."""
    from mtjo_bench.framework.runs import execute_run

    from mtjo_bench.framework.experiment import _stored_config, _variant_rows

    exp = resolve_experiment(small_experiment(runs=3), host=HOST)
    specs = list(expand_runs(exp))
    results = [execute_run(s, HOST) for s in specs]
    with ResultStore(tmp_path) as store:
        store.register_experiment(exp.name, exp.source, _stored_config(exp), _variant_rows(specs))
        for r in results[:2]:
            store.write(r)
        first = store.runs_frame()
        assert len(first) == 2
        first["fitness"] = -1.0  # a caller changing its copy changes nothing stored
        del first["status"]
        again = store.runs_frame()
        assert "status" in again.columns and (again["fitness"] != -1.0).all() and len(again) == 2
        kept = again["run"].tolist()
        again.loc[again.index[0], "run"] = 99  # a write into a cell, too
        hist = store.history_frame()
        hist.iloc[0, hist.columns.get_loc("best_fitness")] = -5.0
        assert store.runs_frame()["run"].tolist() == kept and store.history_frame()["best_fitness"].iloc[0] != -5.0
        assert store._frames[("_read_runs_frame", None)][1] is not again  # a copy, not the cached frame
        n_hist = len(store.history_frame())
        store.write(results[2])  # this connection writes
        assert len(store.runs_frame()) == 3 and len(store.run_details()) == 3
        assert len(store.history_frame()) == n_hist * 3 // 2
        with ResultStore(tmp_path) as other:  # another connection writes
            for r in results[3:]:
                other.write(r)
        assert len(store.runs_frame()) == len(results)
        assert sorted(store.runs_frame()["key"]) == sorted(r.spec.key for r in results)


def test_runs_frame_and_run_details_share_one_read_of_the_runs(tmp_path, monkeypatch):
    """The joined runs are queried and their agents decoded once for both frames."""
    run_experiment(resolve_experiment(small_experiment(runs=3), host=HOST), tmp_path, executor=SerialExecutor(host=HOST))
    with ResultStore(tmp_path) as store:
        decoded: list[str] = []
        real = store._decode
        monkeypatch.setattr(store, "_decode",
                            lambda table, key, text, *column: decoded.append(table) or real(table, key, text, *column))
        runs, details = store.runs_frame(), store.run_details()
        n = len(details)
        assert n == 6 and set(runs["key"]) == set(details["key"])
        assert decoded.count("runs") == 2 * n  # agents once (shared) and summaries once
        assert all(isinstance(a, list) and a for a in details["agents"])


def test_identical_configs_under_two_labels_run_once(tmp_path):
    raw = small_experiment(runs=2)
    raw["algorithms"].append({"label": "TJO again", "optimizer": "tjo", "params": {"schedule": "table1"}})
    exp = resolve_experiment(raw, host=HOST)
    summary = run_experiment(exp, tmp_path, executor=SerialExecutor(host=HOST))
    assert summary.ok == 4  # 3 labels, 2 distinct configs, 2 runs each
    runs = ResultStore(tmp_path).runs_frame()
    a = runs[runs["label"] == "TJO"]["fitness"].to_numpy()
    b = runs[runs["label"] == "TJO again"]["fitness"].to_numpy()
    np.testing.assert_array_equal(a, b)


def test_common_random_numbers_and_keys_are_stable():
    exp = resolve_experiment(small_experiment(runs=2), host=HOST)
    specs = expand_runs(exp)
    again = expand_runs(resolve_experiment(small_experiment(runs=2), host=HOST))
    assert [s.key for s in specs] == [s.key for s in again]
    assert len({s.key for s in specs}) == 4
    by_run = {}
    for s in specs:
        by_run.setdefault(s.run_index, set()).add((s.seed_entropy, s.spawn_key))
    assert all(len(v) == 1 for v in by_run.values())  # run r of every algorithm shares its stream


def test_process_pool_matches_serial(tmp_path):
    exp = resolve_experiment(small_experiment(runs=3), host=HOST)
    run_experiment(exp, tmp_path / "s", executor=SerialExecutor(host=HOST))
    run_experiment(exp, tmp_path / "p", executor=ProcessExecutor(jobs=2))
    a = ResultStore(tmp_path / "s").runs_frame().sort_values("key").reset_index(drop=True)
    b = ResultStore(tmp_path / "p").runs_frame().sort_values("key").reset_index(drop=True)
    np.testing.assert_array_equal(a["fitness"].to_numpy(), b["fitness"].to_numpy())
    ha = ResultStore(tmp_path / "s").history_frame().sort_values(["label", "run", "iteration"])
    hb = ResultStore(tmp_path / "p").history_frame().sort_values(["label", "run", "iteration"])
    np.testing.assert_array_equal(ha["best_fitness"].to_numpy(), hb["best_fitness"].to_numpy())


def test_report_frames_hold_only_the_runs_the_experiment_asks_for(tmp_path):
    run_experiment(resolve_experiment(small_experiment(runs=3), host=HOST), tmp_path, executor=SerialExecutor(host=HOST))
    run_experiment(resolve_experiment(small_experiment(runs=1), host=HOST), tmp_path, executor=SerialExecutor(host=HOST))  # same configs, fewer runs
    with ResultStore(tmp_path) as store:
        runs = store.runs_frame()
        assert sorted(runs["run"].unique()) == [0] and len(runs) == 2
        assert set(store.history_frame()["run"]) == {0}
        assert store.count_runs() == {"ok": 6}  # nothing stored was lost


def test_summary_keeps_a_label_whose_every_run_failed(tmp_path, host_with):
    from mtjo_bench.framework.stats import summary_table

    class AlwaysBoom(Boom):
        name = "always_boom"

        def step(self, state, ctx):
            raise RuntimeError("always")

    host = host_with(_registering(AlwaysBoom))
    raw = small_experiment(runs=2)
    raw["algorithms"].append({"label": "Dead", "optimizer": "always_boom"})
    run_experiment(resolve_experiment(raw, host=host), tmp_path, executor=SerialExecutor(host=host))
    with ResultStore(tmp_path) as store:
        table = summary_table(store.runs_frame())
    dead = table[table["label"] == "Dead"].iloc[0]
    assert dead["runs"] == 0 and dead["failed"] == 2 and np.isnan(dead["mean"])


class _LateBoom(Optimizer):
    """Raises in its step of iteration 3 (``state.t`` is the iteration being computed)."""

    name = "late_boom"
    Params = _BoomParams

    def step(self, state, ctx):
        if state.t == 3:
            raise RuntimeError("late failure")
        return state.X + 0.0


def test_a_failed_run_records_the_iterations_it_completed(tmp_path, host_with):
    host = host_with(_registering(_LateBoom))
    raw = small_experiment(runs=1)
    raw["algorithms"] = [{"label": "Late", "optimizer": "late_boom"}]
    exp = resolve_experiment(raw, host=host)
    run_experiment(exp, tmp_path, executor=SerialExecutor(host=host))
    row = ResultStore(tmp_path).runs_frame().iloc[0]
    assert row["status"] == "failed" and "late failure" in row["error"]
    assert row["iterations"] == 2  # completed before the failing one


def test_a_run_whose_output_cannot_be_stored_records_its_iterations(tmp_path, host_with):
    from mtjo_bench import Strategy

    class Odd(Strategy):
        name = "odd_stats"
        requires = frozenset({"end_of_iteration"})

        def end_of_iteration(self, state, ctx):
            self.stats["obj"] = object()

    class Plugin:
        @hookimpl
        def mtjo_register_strategies(self, registry):
            registry.add(Odd)

    host = host_with(Plugin())
    raw = small_experiment(runs=1)
    raw["algorithms"] = [{"label": "T", "optimizer": "tjo", "strategies": [{"name": "odd_stats"}]}]
    run_experiment(resolve_experiment(raw, host=host), tmp_path, executor=SerialExecutor(host=host))
    row = ResultStore(tmp_path).runs_frame().iloc[0]
    assert row["status"] == "failed" and "cannot be stored" in row["error"]
    assert row["iterations"] == 5  # every iteration ran; only the output was refused


class _Unencodable(Executor):
    """Serial executor whose results carry a value JSON cannot hold (as a faulty executor plugin might)."""

    def map(self, specs):
        for res in SerialExecutor(host=HOST).map(specs):
            res.agents[0]["components"] = {"odd": object()}
            yield res


def test_the_store_keeps_the_progress_of_a_result_it_cannot_encode(tmp_path):
    seen = []
    summary = run_experiment(resolve_experiment(small_experiment(runs=1), host=HOST), tmp_path,
                             executor=_Unencodable(), on_result=lambda res, i, n: seen.append(res))
    # counted and reported as what was stored, not as the ok result the executor gave
    assert summary.failed == 2 and summary.ok == 0 and [r.status for r in seen] == ["failed", "failed"]
    assert all(r.progress_known and r.iterations == 5 for r in seen)
    rows = ResultStore(tmp_path).runs_frame()
    assert (rows["status"] == "failed").all() and rows["error"].str.contains("result cannot be stored").all()
    # the run itself completed: its iterations and evaluations are kept beside the reason
    assert (rows["iterations"] == 5).all() and (rows["total_evaluations"] > 0).all()


class _Stop(BaseException):
    """A BaseException of a plugin's own (not an Exception)."""


@pytest.mark.parametrize("fault", [lambda: sys.exit(0), lambda: sys.exit(3), lambda: (_ for _ in ()).throw(_Stop())])
def test_a_plugin_that_exits_or_raises_a_base_exception_fails_its_own_runs_only(tmp_path, host_with, fault):
    class Exiting(Optimizer):
        name = "exiting"
        Params = OptimizerParams

        def step(self, state, ctx):
            if state.t == 2:
                fault()
            return state.X.copy()

    host = host_with(_registering(Exiting))
    raw = small_experiment(runs=2)
    raw["algorithms"].insert(0, {"label": "X", "optimizer": "exiting"})  # first: the others must still run
    summary = run_experiment(resolve_experiment(raw, host=host), tmp_path, executor=SerialExecutor(host=host))
    runs = ResultStore(tmp_path).runs_frame()
    assert summary.ok + summary.failed == len(runs["key"].unique()) == 6
    assert set(runs.loc[runs["status"] == "failed", "label"]) == {"X"}
    assert (runs.loc[runs["label"] != "X", "status"] == "ok").all()
    errors = runs.loc[runs["label"] == "X", "error"]
    assert errors.str.contains("SystemExit|_Stop").all(), errors.tolist()


def test_ctrl_c_inside_a_run_still_stops_the_experiment(tmp_path, host_with):
    class Interrupted(Optimizer):
        name = "interrupted"
        Params = OptimizerParams

        def step(self, state, ctx):  # a real Ctrl-C (a plugin's own KeyboardInterrupt fails its run: test_faults)
            import os
            import signal
            import time

            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(5)  # the signal arrives first
            return state.X

    host = host_with(_registering(Interrupted))
    raw = small_experiment(runs=1)
    raw["algorithms"].insert(0, {"label": "I", "optimizer": "interrupted"})
    with pytest.raises(KeyboardInterrupt):
        run_experiment(resolve_experiment(raw, host=host), tmp_path, executor=SerialExecutor(host=host))


def test_a_plugin_that_changes_the_working_folder_has_it_changed_back(tmp_path, host_with, monkeypatch):
    import os

    class Wanderer(Optimizer):
        name = "wanderer"
        Params = OptimizerParams

        def step(self, state, ctx):
            os.chdir(tmp_path / "elsewhere")
            return state.X.copy()

    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path)
    host = host_with(_registering(Wanderer))
    raw = small_experiment(runs=1)
    raw["algorithms"] = [{"label": "W", "optimizer": "wanderer"}, {"label": "T", "optimizer": "tjo"}]
    summary = run_experiment(resolve_experiment(raw, host=host), "out", executor=SerialExecutor(host=host))
    assert summary.ok == 2 and os.getcwd() == str(tmp_path)
    assert (tmp_path / "out" / "results.sqlite").is_file() and not (tmp_path / "elsewhere" / "out").exists()
