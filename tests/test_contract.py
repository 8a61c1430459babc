"""Contract tests, parametrized over every registered optimizer and preset."""

from __future__ import annotations

import numpy as np
import pytest

from mtjo_bench.framework.config import resolve_experiment
from mtjo_bench.framework.loop import Budget, run_search
from mtjo_bench.framework.problem import Evaluation, Problem, ProblemParams
from mtjo_bench.framework.registry import Preset, get_host
from mtjo_bench.framework.runs import build_run, expand_runs, execute_run

HOST = get_host()
OPTIMIZERS = HOST.optimizers.names()


class _Params(ProblemParams):
    dim: int = 6


class Recorder(Problem):
    """Shifted sphere on asymmetric bounds that records every evaluated row."""

    name = "recorder"
    Params = _Params

    def __init__(self, params=_Params(), poison: str | None = None) -> None:
        super().__init__(params)
        self.lo = np.linspace(-3.0, -1.0, params.dim)
        self.hi = np.linspace(2.0, 7.0, params.dim)
        self.seen: list[np.ndarray] = []
        self.rows = 0
        self.poison = poison

    def bounds(self, agent=0):
        return self.lo.copy(), self.hi.copy()

    def evaluate(self, X, agent=0, team=None):
        X = np.asarray(X)
        self.seen.append(X.copy())
        self.rows += X.shape[0]
        f = np.sum((X - 0.5) ** 2, axis=1)
        if self.poison is not None:
            bad = X[:, 0] < np.median(X[:, 0])
            f = np.where(bad, np.inf if self.poison == "inf" else np.nan, f)
        return Evaluation(f, np.zeros_like(f), {"sq": f})


def _instances(name: str, problem: Problem):
    """Optimizer and strategies of registry entry ``name`` (presets expanded via config)."""
    entry = HOST.optimizers.get(name).obj
    raw = {"name": "c", "runs": 1, "seed": 1, "population": 12, "budget": {"iterations": 3},
           "problem": {"name": "sphere", "params": {"dim": problem.dimension()}},
           "algorithms": [{"label": name, "optimizer": name}]}
    spec = expand_runs(resolve_experiment(raw))[0]
    alg = spec.config["algorithm"]
    ocls = HOST.optimizers.get(alg["optimizer"]).obj
    strategies = [HOST.strategies.get(s).obj(HOST.strategies.get(s).obj.Params.model_validate(p))
                  for s, p in alg["strategies"]]
    assert isinstance(entry, Preset) == bool(entry is not ocls and isinstance(entry, Preset))
    return ocls(ocls.Params.model_validate(alg["params"])), strategies


def _run(name, problem, budget, seed=3, population=12):
    opt, strategies = _instances(name, problem)
    return run_search(problem, [opt], [strategies], budget, population, [np.random.default_rng(seed)])


@pytest.mark.parametrize("name", OPTIMIZERS)
def test_bounds_respected(name):
    p = Recorder()
    _run(name, p, Budget(iterations=8))
    allx = np.concatenate(p.seen)
    assert np.all(allx >= p.lo) and np.all(allx <= p.hi), f"{name} evaluated a point outside the bounds"


@pytest.mark.parametrize("name", OPTIMIZERS)
@pytest.mark.parametrize("budget", [37, 100, 251])
def test_evaluation_budget_exact(name, budget):
    p = Recorder()
    out = _run(name, p, Budget(evaluations=budget))
    # the one extra row is the final re-scoring of the best, which is reporting and not charged
    assert p.rows == budget + 1, f"{name}: problem saw {p.rows} rows for a budget of {budget}"
    assert out.agents[0].evaluations == budget
    hist = out.agents[0].history
    assert hist[-1, 1] == budget and np.all(np.diff(hist[:, 1]) >= 0)


@pytest.mark.parametrize("name", OPTIMIZERS)
def test_iteration_budget_counts(name):
    p = Recorder()
    out = _run(name, p, Budget(iterations=6))
    assert out.iterations == 6
    hist = out.agents[0].history
    assert hist.shape[0] == 7 and list(hist[:, 0]) == list(range(7))
    assert out.agents[0].evaluations == p.rows - 1  # every search row counted (minus the final re-scoring)
    assert np.all(np.diff(hist[:, 2]) <= 0), "best fitness got worse"


@pytest.mark.parametrize("name", OPTIMIZERS)
def test_same_seed_same_result(name):
    a = _run(name, Recorder(), Budget(iterations=5), seed=99)
    b = _run(name, Recorder(), Budget(iterations=5), seed=99)
    c = _run(name, Recorder(), Budget(iterations=5), seed=100)
    assert a.agents[0].fitness == b.agents[0].fitness
    np.testing.assert_array_equal(a.agents[0].history, b.agents[0].history)
    np.testing.assert_array_equal(a.agents[0].best_x, b.agents[0].best_x)
    assert not np.array_equal(a.agents[0].best_x, c.agents[0].best_x)


@pytest.mark.parametrize("poison", ["inf", "nan"])
@pytest.mark.parametrize("name", OPTIMIZERS)
def test_inf_nan_fitness_does_not_crash(name, poison):
    out = _run(name, Recorder(poison=poison), Budget(iterations=5))
    f = out.agents[0].fitness
    assert not np.isnan(f), "NaN must be turned into +inf, never kept"
    assert np.isfinite(f), f"{name}: half the space is finite, a finite best must be kept"


def test_execute_run_is_deterministic_through_specs():
    raw = {"name": "d", "runs": 2, "seed": 5, "population": 8, "budget": {"iterations": 4},
           "problem": {"name": "rastrigin", "params": {"dim": 3}},
           "algorithms": [{"label": n, "optimizer": n} for n in OPTIMIZERS]}
    specs = expand_runs(resolve_experiment(raw))
    first = [execute_run(s) for s in specs]
    again = [execute_run(s) for s in specs]
    assert all(r.status == "ok" for r in first), [r.error for r in first if r.status != "ok"]
    assert [r.agents[0]["fitness"] for r in first] == [r.agents[0]["fitness"] for r in again]
    problem, *_ = build_run(specs[0])
    assert problem.dimension() == 3
