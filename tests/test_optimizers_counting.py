"""Exact evaluation counting: HHO's dives and SciPy's trials are charged to the budget."""

from __future__ import annotations

import numpy as np
import pytest

from _optimizer_helpers import ALL_OPTIMIZERS, optimizer, problem
from mtjo_bench.framework.loop import Budget, run_search
from mtjo_bench.framework.registry import get_host

HOST = get_host()


class _Counting:
    """Wraps a problem and counts every row it is asked to evaluate."""

    def __init__(self, inner):
        self.inner = inner
        self.rows = 0
        self.calls = []

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def evaluate(self, X, agent=0, team=None):
        self.rows += len(X)
        self.calls.append(len(X))
        return self.inner.evaluate(X, agent=agent, team=team)


def _run(name, budget, population=20, seed=3):
    prob = _Counting(problem("rastrigin", 10))
    out = run_search(prob, [optimizer(name)], [[]], budget, population, [np.random.default_rng(seed)])
    return prob, out


@pytest.mark.parametrize("budget", [537, 1000, 20])
def test_hho_dives_are_counted_and_budget_is_exact(budget):
    prob, out = _run("hho", Budget(evaluations=budget))
    # every row the problem saw, except the final (uncharged) re-scoring of the best
    assert prob.rows - 1 == out.evaluations == budget
    hist = out.agents[0].history
    per_iteration = np.diff(hist[:, 1])
    if budget > 20:
        assert per_iteration.max() > 20, "some iteration must have spent evaluations on dives"
        full = per_iteration[:-1]  # the last iteration may be cut by the budget
        assert np.all(full >= 20) and np.all(full <= 40)  # n moves + at most one Z per hawk


def test_hho_iteration_cost_is_n_plus_failed_dives():
    prob, out = _run("hho", Budget(iterations=15))
    # per iteration: one batch of n (moves and Y), then one batch of the failed Y's Z
    calls = prob.calls[1:-1]  # drop the initial population and the final re-scoring
    assert sum(calls) == out.evaluations - 20
    assert calls.count(20) == 15


@pytest.mark.parametrize("name", ALL_OPTIMIZERS)
def test_evaluation_budget_is_never_exceeded(name):
    prob, out = _run(name, Budget(evaluations=333))
    assert out.evaluations == 333
    assert prob.rows - 1 == 333


def test_scipy_de_one_batch_per_generation_and_deterministic():
    prob, out = _run("scipy_de", Budget(iterations=10))
    assert prob.calls[1:-1] == [20] * 10
    _, again = _run("scipy_de", Budget(iterations=10))
    assert again.agents[0].fitness == out.agents[0].fitness
    _, other = _run("scipy_de", Budget(iterations=10), seed=4)
    assert other.agents[0].fitness != out.agents[0].fitness


def test_scipy_de_rejects_tiny_population():
    with pytest.raises(ValueError, match="at least 5"):
        _run("scipy_de", Budget(iterations=2), population=4)


def test_scipy_de_refuses_an_untested_scipy_in_one_line(monkeypatch):
    from mtjo_bench.framework.config import resolve_experiment
    from mtjo_bench.framework.errors import ConfigError
    from mtjo_bench.plugins.optimizers import scipy_de

    scipy_de.check_scipy_version("1.17.1")
    scipy_de.check_scipy_version("2.0.0rc1")
    for old in ("1.11.4", "1.16.2", "nonsense"):
        with pytest.raises(ValueError, match=rf"SciPy >= 1\.17; SciPy {old} is installed: pip install 'scipy>=1\.17'"):
            scipy_de.check_scipy_version(old)
    monkeypatch.setattr(scipy_de, "version", lambda name: "1.14.1")
    raw = {"name": "v", "runs": 1, "seed": 1, "population": 8, "budget": {"iterations": 2},
           "problem": {"name": "sphere", "params": {"dim": 3}},
           "algorithms": [{"label": "DE", "optimizer": "scipy_de"}]}
    with pytest.raises(ConfigError) as info:
        resolve_experiment(raw, host=HOST)
    msg = str(info.value)
    assert "SciPy 1.14.1 is installed" in msg and "Traceback" not in msg
    assert len(msg.strip().splitlines()) == 1, msg
