"""The evaluation-level trace of problems with a known optimum (f - f_opt over evaluations)."""

from __future__ import annotations

import numpy as np
import pytest

from mtjo_bench.framework.config import resolve_experiment
from mtjo_bench.framework.loop import Budget, run_search
from mtjo_bench.framework.problem import Evaluation
from mtjo_bench.framework.registry import get_host
from mtjo_bench.framework.runs import execute_run, expand_runs

from _optimizer_helpers import optimizer


class Recording:
    """Wraps a problem and keeps every evaluated value, in evaluation order."""

    def __init__(self, inner):
        self.inner, self.values = inner, []

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def evaluate(self, X, agent=0, team=None) -> Evaluation:
        ev = self.inner.evaluate(X, agent, team)
        self.values.extend(ev.fitness.tolist())
        return ev


@pytest.mark.parametrize("opt", ["hho", "cmaes", "tjo"])
def test_trace_is_every_improvement_of_the_best_evaluated_value(opt):
    inner = get_host().problems.get("bbob").obj.from_params({"function": 3, "instance": 1, "dim": 4})
    prob = Recording(inner)
    out = run_search(prob, [optimizer(opt)], [[]], Budget(evaluations=777), 12, [np.random.default_rng(5)])
    values = np.asarray(prob.values[:-1])  # the last call is the final, uncharged re-scoring
    assert values.size == 777 == out.evaluations
    best = np.minimum.accumulate(values)
    first = np.flatnonzero(np.concatenate([[True], best[1:] < best[:-1]]))
    expected = np.column_stack([first + 1, best[first]])
    np.testing.assert_array_equal(out.agents[0].trace, expected)
    assert out.agents[0].trace[0, 0] == 1 and out.agents[0].trace[-1, 1] == out.agents[0].fitness


def test_runs_store_optimum_and_trace_only_where_the_optimum_is_known():
    # the textbook sphere on [1, 2]^2 does not contain its optimum: f_opt is unknown there
    raw = {"name": "t", "runs": 1, "seed": 3, "population": 6, "budget": {"evaluations": 40},
           "problems": [{"name": "bbob", "params": {"function": 2, "dim": 2}},
                        {"name": "sphere", "params": {"dim": 2, "lower": 1.0, "upper": 2.0, "shift": False}}],
           "algorithms": [{"label": "RS", "optimizer": "random_search"}]}
    exp = resolve_experiment(raw, host=get_host())
    results = [execute_run(s, get_host()) for s in expand_runs(exp)]
    bbob = results[0].agents[0]
    assert bbob["optimum"] == pytest.approx(get_host().problems.get("bbob").obj.from_params(
        {"function": 2, "dim": 2}).optimum())
    assert bbob["trace"][-1][1] == bbob["fitness"] and bbob["trace"][-1][0] <= 40
    for r in results[1:]:
        assert "optimum" not in r.agents[0] and "trace" not in r.agents[0]
