"""Restarting rows: ``Context.restart`` and the restart strategy of docs/hooks.md on TJO."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from _optimizer_helpers import optimizer, problem
from _strategy_util import make_state
from mtjo_bench.framework.loop import Budget, ranking, run_search
from mtjo_bench.framework.optimizer import Evaluated, Strategy
from mtjo_bench.framework.problem import Evaluation

DOC = Path(__file__).resolve().parents[1] / "docs" / "hooks.md"


def _doc_example() -> dict:
    """The restart strategy exactly as docs/hooks.md prints it, executed."""
    text = DOC.read_text()
    block = re.search(r"## Example: a restart strategy.*?```python\n(.*?)```", text, re.S).group(1)
    namespace: dict = {}
    exec(compile(block, str(DOC), "exec"), namespace)
    return namespace


def _cand(X, f, v=None, evaluated=None) -> Evaluated:
    X = np.asarray(X, dtype=float)
    f = np.asarray(f, dtype=float)
    v = np.zeros_like(f) if v is None else np.asarray(v, dtype=float)
    ok = np.ones(f.shape, dtype=bool) if evaluated is None else np.asarray(evaluated)
    return Evaluated(X, Evaluation(f, v, {}), ok)


def test_restart_replaces_rows_and_resets_their_personal_bests():
    ctx, st = make_state(problem("sphere", 3, shift=False), 6, seed=2)
    best = (st.best_x.copy(), st.best_f)
    worse = st.fitness.max() + 1.0
    rows = np.array([1, 4])
    new = np.full((2, 3), 2.5)
    # the mechanics with values chosen here: _restart and _accept skip the check that the rows came from
    # ctx.evaluate (tests/test_plugin_output_checks.py tests that check)
    taken = ctx._restart(rows, _cand(new, [worse, worse]))
    assert taken.tolist() == [True, True]
    np.testing.assert_array_equal(st.X[rows], new)
    np.testing.assert_array_equal(st.pbest_X[rows], new)
    assert st.pbest_f[rows].tolist() == [worse, worse] and st.fitness[rows].tolist() == [worse, worse]
    assert st.ind_stall[rows].tolist() == [-1, -1]  # 0 after the iteration's increment
    np.testing.assert_array_equal(st.best_x, best[0])
    assert st.best_f == best[1], "a worse restart must not lose the global best"
    # accept(force=True), by contrast, keeps the better personal best
    other = np.array([2])
    before = st.pbest_X[other].copy()
    ctx._accept(other, _cand(new[:1], [worse]), force=True)
    np.testing.assert_array_equal(st.X[other], new[:1])
    np.testing.assert_array_equal(st.pbest_X[other], before)


def test_restart_updates_the_global_best_and_skips_unevaluated_rows():
    ctx, st = make_state(problem("sphere", 3, shift=False), 6, seed=3)
    keep = st.X[5].copy()
    taken = ctx._restart(np.array([0, 5]), _cand(np.zeros((2, 3)), [0.0, np.inf], evaluated=[True, False]))
    assert taken.tolist() == [True, False]
    assert st.best_f == 0.0 and np.array_equal(st.best_x, np.zeros(3))
    np.testing.assert_array_equal(st.X[5], keep)


class Scheduled(Strategy):
    """Re-samples the worst half at iterations 15 and 25; ``how`` puts the rows in.

    By then every personal best is far better than a uniform sample.
    """

    name = "scheduled_restart"
    requires = frozenset({"end_of_iteration"})

    def __init__(self, how: str) -> None:
        super().__init__(self.Params())
        self.how = how

    def end_of_iteration(self, state, ctx) -> None:
        if state.t not in (15, 25):
            return
        rows = ranking(state.fitness, state.violation, ctx.comparison)[state.n // 2:]
        cand = ctx.evaluate(state.lower + state.rng.random((rows.size, state.d)) * state.span)
        if self.how == "restart":
            ctx.restart(rows, cand)
        elif self.how == "force":
            ctx.accept(rows, cand, force=True)


def _recorded_tjo_run(strategy, seed: int = 5, iterations: int = 30):
    prob = problem("sphere", 6, shift=False)
    seen: list[np.ndarray] = []
    plain = prob.evaluate

    def recording(X, agent=0, team=None):
        seen.append(np.array(X, copy=True))
        return plain(X, agent=agent, team=team)

    prob.evaluate = recording
    out = run_search(prob, [optimizer("tjo")], [[strategy]], Budget(iterations=iterations), 10,
                     [np.random.default_rng(seed)])
    return seen, out


def test_restart_has_an_effect_on_tjo_where_a_forced_accept_has_none():
    none, out_none = _recorded_tjo_run(Scheduled("none"))
    force, _ = _recorded_tjo_run(Scheduled("force"))
    restart, out_restart = _recorded_tjo_run(Scheduled("restart"))
    assert len(none) == len(force) == len(restart) and out_restart.evaluations == out_none.evaluations
    # TJO builds its moves from personal bests and the best only: rows forced in
    # without resetting their personal bests change none of its candidates ...
    for a, b in zip(none, force):
        np.testing.assert_array_equal(a, b)
    # ... while after a restart its candidates start from the new rows
    first = 1 + 15 + 1  # initial population, iterations 1-15 and the restart batch are equal
    assert all(np.array_equal(a, b) for a, b in zip(none[:first], restart[:first]))
    assert not np.array_equal(none[first], restart[first])


def test_the_doc_restart_strategy_runs_on_tjo():
    Restart = _doc_example()["Restart"]
    strategy = Restart(Restart.Params(patience=2, fraction=0.5))
    seen, out = _recorded_tjo_run(strategy, iterations=40)
    restarts = strategy.stats["restarts"]
    assert restarts >= 1 and strategy.stats["rows"] == 5 * restarts
    assert out.evaluations == 10 + 40 * 10 + 5 * restarts
    assert np.all(np.diff(out.agents[0].history[:, 2]) <= 0)
