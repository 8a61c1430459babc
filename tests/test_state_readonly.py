"""The framework's part of the search state is read-only to plugins: a plugin that writes it
fails its run at once, with one line naming the plugin, the field, its line and the fix."""

from __future__ import annotations

import numpy as np
import pytest

from mtjo_bench import Optimizer, Strategy, hookimpl
from mtjo_bench.framework.errors import StateWriteError
from mtjo_bench.framework.executors import SerialExecutor
from mtjo_bench.framework.config import resolve_experiment
from mtjo_bench.framework.experiment import run_experiment
from mtjo_bench.framework.loop import Budget, run_search
from mtjo_bench.framework.optimizer import FRAMEWORK_OWNED, framework_set
from mtjo_bench.framework.registry import build_host, get_host
from mtjo_bench.framework.store import ResultStore
from mtjo_bench.testing import check_optimizer, check_strategy

from _optimizer_helpers import hand_state
from conftest import small_experiment

HOST = get_host()


def _sphere():
    return HOST.problems.get("sphere").obj.from_params({"dim": 3})


def _step(state):
    return state.X + 0.1 * state.span * state.rng.normal(size=state.X.shape)


# one writer per kind of write; the line doing it is the line the message must name
WRITES = {
    "X in place": (lambda st: st.X.__iadd__(1.0), "wrote to state.X in place"),
    "fitness zeroed": (lambda st: st.fitness.__setitem__(slice(None), 0.0), "wrote to state.fitness in place"),
    "best_x in place": (lambda st: st.best_x.__setitem__(slice(None), 0.0), "wrote to state.best_x in place"),
    "bounds widened": (lambda st: st.lower.__isub__(10.0), "wrote to state.lower in place"),
    "pbest clipped": (lambda st: np.clip(st.pbest_X, 0, 1, out=st.pbest_X), "wrote to state.pbest_X in place"),
    "best_f assigned": (lambda st: setattr(st, "best_f", -1e9), "assigned state.best_f"),
    "X assigned": (lambda st: setattr(st, "X", st.X * 0), "assigned state.X"),
    "stall assigned": (lambda st: setattr(st, "stall", 0), "assigned state.stall"),
}


class _Writer(Optimizer):
    name = "state_writer"
    write = None

    def step(self, state, ctx):
        type(self).write(state)
        return _step(state)


class _Plain(Optimizer):
    name = "plain_step"

    def step(self, state, ctx):
        return _step(state)


@pytest.mark.parametrize("case", WRITES)
def test_an_optimizer_writing_the_state_fails_naming_itself_and_the_field(monkeypatch, case):
    write, says = WRITES[case]
    monkeypatch.setattr(_Writer, "write", staticmethod(write))
    with pytest.raises(StateWriteError) as info:
        run_search(_sphere(), [_Writer(_Writer.Params())], [[]], Budget(iterations=3), 6,
                   [np.random.default_rng(0)])
    msg = str(info.value)
    assert msg.startswith(f"optimizer 'state_writer' {says} in step() (iteration 1) at test_state_readonly.py:"), msg
    assert msg.endswith("return new positions from step() instead and keep private state in state.memory"), msg
    assert "\n" not in msg


class _StrategyWriter(Strategy):
    name = "state_writing_strategy"
    requires = frozenset({"guidance"})
    hook = ""

    def _maybe(self, hook, state):
        if type(self).hook == hook:
            state.X[0] = state.lower

    def setup(self, state, ctx):
        self._maybe("setup", state)

    def after_update(self, state, ctx):
        self._maybe("after_update", state)

    def end_of_iteration(self, state, ctx):
        self._maybe("end_of_iteration", state)

    def guidance_centre(self, state, ctx, centre):
        self._maybe("guidance_centre", state)
        return centre


ROWS_FIX = "change rows through ctx.accept() or ctx.restart() instead"


@pytest.mark.parametrize("hook, where, fix", [
    ("setup", "setup()", ROWS_FIX), ("after_update", "after_update() (iteration 1)", ROWS_FIX),
    ("end_of_iteration", "end_of_iteration() (iteration 1)", ROWS_FIX),
    ("guidance_centre", "guidance_centre() (iteration 1)", "return the new centre instead"),
])
def test_a_strategy_writing_the_state_is_blamed_not_its_optimizer(monkeypatch, hook, where, fix):
    monkeypatch.setattr(_StrategyWriter, "hook", hook)
    tjo = HOST.optimizers.get("tjo").obj
    with pytest.raises(StateWriteError) as info:
        run_search(_sphere(), [tjo(tjo.Params())], [[_StrategyWriter(_StrategyWriter.Params())]],
                   Budget(iterations=3), 6, [np.random.default_rng(0)])
    msg = str(info.value)
    assert msg.startswith(f"strategy 'state_writing_strategy' wrote to state.X in place in {where} at "
                          "test_state_readonly.py:"), msg
    assert fix in msg and "optimizer 'tjo'" not in msg


def test_an_unrelated_value_error_passes_through_unchanged(monkeypatch):
    def boom(st):
        raise ValueError("the update rule's own error")

    monkeypatch.setattr(_Writer, "write", staticmethod(boom))
    with pytest.raises(ValueError, match="^the update rule's own error$"):
        run_search(_sphere(), [_Writer(_Writer.Params())], [[]], Budget(iterations=2), 6, [np.random.default_rng(0)])


def test_every_field_but_memory_is_refused_and_memory_is_free():
    st = hand_state(np.zeros((3, 2)), [1.0, 2.0, 3.0], -1, 1, seed=0)
    assert FRAMEWORK_OWNED == {f for f in type(st).__dataclass_fields__} - {"memory"}
    for name in FRAMEWORK_OWNED:
        with pytest.raises(StateWriteError, match=f"^state.{name} belongs to the framework$"):
            setattr(st, name, getattr(st, name))
        value = getattr(st, name)
        if isinstance(value, np.ndarray):
            assert not value.flags.writeable, name
    st.memory["velocity"] = np.ones((3, 2))  # the plugin's own
    st.memory["velocity"][0] = 2.0
    framework_set(st, "stall", 4)  # the framework's way in
    assert st.stall == 4


def test_a_plugin_keeping_the_old_best_keeps_its_value():
    """best_x is replaced on improvement, never written: a reference a plugin kept stays valid."""
    kept = []

    class Keeper(_Plain):
        def step(self, state, ctx):
            kept.append((state.best_x, state.best_x.copy()))
            return _step(state)

    run_search(_sphere(), [Keeper(Keeper.Params())], [[]], Budget(iterations=10), 6, [np.random.default_rng(1)])
    assert all(np.array_equal(ref, value) for ref, value in kept)
    assert len({id(ref) for ref, _ in kept}) > 1  # the best did improve


class _Plugin:
    @hookimpl
    def mtjo_register_optimizers(self, registry):
        registry.add(_Writer)
        registry.add(_Plain)

    @hookimpl
    def mtjo_register_strategies(self, registry):
        registry.add(_StrategyWriter)


def test_the_run_fails_and_the_experiment_goes_on(tmp_path, monkeypatch):
    monkeypatch.setattr(_Writer, "write", staticmethod(WRITES["fitness zeroed"][0]))
    host = build_host(plugins=[_Plugin()])
    raw = small_experiment(runs=2, algorithms=[{"label": "W", "optimizer": "state_writer"},
                                               {"label": "P", "optimizer": "plain_step"}])
    summary = run_experiment(resolve_experiment(raw, host=host), tmp_path, executor=SerialExecutor(host=host))
    assert (summary.ok, summary.failed) == (2, 2)
    runs = ResultStore(tmp_path, create=False).runs_frame()
    bad = runs[runs.label == "W"]
    assert set(bad.status) == {"failed"} and set(runs[runs.label == "P"].status) == {"ok"}
    assert all("StateWriteError: optimizer 'state_writer' wrote to state.fitness in place" in e for e in bad.error)


def test_check_reports_a_write_to_the_state(monkeypatch):
    monkeypatch.setattr(_Writer, "write", staticmethod(WRITES["best_f assigned"][0]))
    host = build_host(plugins=[_Plugin()])
    verdicts = {r.check: r for r in check_optimizer("state_writer", host)}
    assert not verdicts["state"].passed
    assert verdicts["state"].detail.startswith("optimizer 'state_writer' assigned state.best_f in step()")
    assert {r.check: r.passed for r in check_optimizer("plain_step", host)}["state"]
    monkeypatch.setattr(_StrategyWriter, "hook", "end_of_iteration")
    verdicts = {r.check: r for r in check_strategy("state_writing_strategy", host)}
    assert not verdicts["state"].passed and "strategy 'state_writing_strategy' wrote to state.X" in verdicts["state"].detail


def test_a_problem_that_writes_its_input_in_place_works_whatever_the_optimizer_returns(tmp_path, host_with):
    """An optimizer may return the read-only state itself (no move this iteration); the problem
    then still gets an array it may clip in place, as a problem written from the README might."""
    from conftest import small_experiment

    from mtjo_bench import Evaluation, Optimizer, OptimizerParams, Problem, ProblemParams, hookimpl
    from mtjo_bench.framework.config import resolve_experiment
    from mtjo_bench.framework.executors import SerialExecutor
    from mtjo_bench.framework.experiment import run_experiment
    from mtjo_bench.framework.store import ResultStore

    class Clipping(Problem):
        name = "clipping_sphere"
        Params = ProblemParams

        def bounds(self, agent=0):
            return np.full(3, -1.0), np.full(3, 1.0)

        def evaluate(self, X, agent=0, team=None):
            X[X < -0.5] = -0.5  # in place, on its own input
            return Evaluation((X**2).sum(axis=1), np.zeros(len(X)), {})

    class Still(Optimizer):
        name = "still"
        Params = OptimizerParams

        def step(self, state, ctx):
            return state.X  # the state itself, read-only

    class Plugin:
        @hookimpl
        def mtjo_register_problems(self, registry):
            registry.add(Clipping)

        @hookimpl
        def mtjo_register_optimizers(self, registry):
            registry.add(Still)

    host = host_with(Plugin())
    raw = small_experiment(runs=1, problem={"name": "clipping_sphere"},
                           algorithms=[{"label": "S", "optimizer": "still"}], bound_handling="random")
    summary = run_experiment(resolve_experiment(raw, host=host), tmp_path, executor=SerialExecutor(host=host))
    runs = ResultStore(tmp_path).runs_frame()
    assert summary.failed == 0 and (runs["status"] == "ok").all(), runs["error"].tolist()
