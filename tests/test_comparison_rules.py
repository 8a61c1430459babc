"""Comparison rules: fitness (the paper), feasibility first (Deb), epsilon level (Takahama and Sakai)."""

from __future__ import annotations

import numpy as np
import pytest

from mtjo_bench.framework.config import resolve_experiment
from mtjo_bench.framework.errors import ConfigError
from mtjo_bench.framework.loop import (
    Budget, EpsilonLevel, EpsilonSchedule, better, ranking, run_search,
)
from mtjo_bench.framework.problem import Evaluation, Problem, ProblemParams
from mtjo_bench.framework.registry import get_host
from mtjo_bench.framework.runconfig import ComparisonRule, RunConfig
from mtjo_bench.framework.runs import expand_runs
from mtjo_bench.plugins.optimizers.tjo import TJO, TJOParams

HOST = get_host()


def _random_rows(seed: int, n: int = 40):
    rng = np.random.default_rng(seed)
    f = rng.integers(0, 5, n).astype(float)  # ties on purpose
    v = np.where(rng.random(n) < 0.3, 0.0, rng.integers(0, 4, n) * 0.5)
    f[rng.random(n) < 0.1] = np.inf
    return f, v


@pytest.mark.parametrize("seed", range(5))
def test_epsilon_zero_is_feasibility_first(seed):
    f, v = _random_rows(seed)
    g, w = _random_rows(seed + 100)
    eps0 = EpsilonLevel(0.0)
    np.testing.assert_array_equal(better(f, v, g, w, eps0), better(f, v, g, w, "feasibility_first"))
    np.testing.assert_array_equal(ranking(f, v, eps0), ranking(f, v, "feasibility_first"))


def test_epsilon_level_compares_fitness_below_the_level_and_violation_above():
    rule = EpsilonLevel(1.0)
    f_new, v_new = np.array([1.0, 5.0, 1.0, 9.0]), np.array([0.9, 0.0, 2.0, 3.0])
    f_old, v_old = np.array([2.0, 4.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.5, 3.0])
    # both within eps: fitness; within vs beyond: violation; equal violations: fitness
    assert better(f_new, v_new, f_old, v_old, rule).tolist() == [True, False, False, False]
    assert better(f_new, v_new, f_old, v_old, "feasibility_first").tolist() == [False, True, False, False]


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("rule", ["fitness", "feasibility_first", EpsilonLevel(0.7)])
def test_ranking_agrees_with_better(seed, rule):
    """No row ranked later is strictly better than a row ranked earlier."""
    f, v = _random_rows(seed)
    order = ranking(f, v, rule)
    fo, vo = f[order], v[order]
    for i in range(len(order) - 1):
        later_better = better(fo[i + 1:], vo[i + 1:], np.full(len(order) - i - 1, fo[i]),
                              np.full(len(order) - i - 1, vo[i]), rule)
        assert not later_better.any()


def test_epsilon_schedule_starts_at_theta_row_and_reaches_zero():
    s = EpsilonSchedule(theta=0.2, control=0.5, cp=2.0)
    v = np.array([5.0, 0.0, 1.0, 3.0, 4.0, 2.0, 9.0, 8.0, 7.0, 6.0])
    eps0 = s.initial(v)
    assert eps0 == 2.0  # sorted: 0 1 2 ...; row int(0.2 * 10) = 2
    levels = [s.level(eps0, p).epsilon for p in np.linspace(0, 1, 11)]
    assert levels[0] == 2.0
    assert levels[1] == pytest.approx(2.0 * (1 - 0.1 / 0.5) ** 2)
    assert all(a >= b for a, b in zip(levels, levels[1:]))
    assert levels[5:] == [0.0] * 6


class _P(ProblemParams):
    pass


class Ring(Problem):
    """Minimise x0 + x1 subject to |x| >= 2 (violation: 2 - |x| when inside)."""

    name = "ring"
    Params = _P

    def __init__(self) -> None:
        super().__init__(_P())

    def bounds(self, agent=0):
        return np.full(2, -5.0), np.full(2, 5.0)

    def evaluate(self, X, agent=0, team=None):
        r = np.linalg.norm(X, axis=1)
        return Evaluation(X.sum(1), np.maximum(2.0 - r, 0.0), {})


def _run(rule, seed=0, schedule=None):
    return run_search(Ring(), [TJO(TJOParams())], [[]], Budget(iterations=30), 20,
                      [np.random.default_rng(seed)], comparison=rule, epsilon=schedule)


def test_epsilon_run_is_deterministic_and_ends_feasible():
    a, b = _run("epsilon"), _run("epsilon")
    assert a.agents[0].fitness == b.agents[0].fitness
    np.testing.assert_array_equal(a.agents[0].history, b.agents[0].history)
    assert a.agents[0].violation == 0.0  # eps reached 0 at 20 % of the run: the end is Deb's rule


def test_unknown_rule_is_refused():
    with pytest.raises(ValueError, match="comparison = 'lexi'"):
        _run("lexi")


def _exp(**over):
    raw = {
        "name": "e", "runs": 1, "seed": 1, "population": 5, "budget": {"iterations": 2},
        "problem": {"name": "sphere", "params": {"dim": 2}},
        "algorithms": [{"label": "tjo", "optimizer": "tjo"}],
    }
    raw.update(over)
    return raw


def test_epsilon_schedule_in_the_experiment_and_the_run_config():
    exp = resolve_experiment(_exp(comparison="epsilon", epsilon={"cp": 3.0}), host=HOST)
    assert exp.comparison == ComparisonRule("epsilon", epsilon=EpsilonSchedule(theta=0.2, control=0.2, cp=3.0))
    cfg = expand_runs(exp)[0].config
    assert cfg.as_dict()["epsilon"] == {"theta": 0.2, "control": 0.2, "cp": 3.0}
    assert RunConfig.from_dict(cfg.as_dict()) == cfg
    # the other rules carry no epsilon key, so their run keys are as before
    assert "epsilon" not in expand_runs(resolve_experiment(_exp(), host=HOST))[0].config.as_dict()


def test_epsilon_table_without_the_epsilon_rule_is_refused():
    with pytest.raises(ConfigError, match=r"\[epsilon\] is the schedule"):
        resolve_experiment(_exp(comparison="feasibility_first", epsilon={"cp": 3.0}), host=HOST)
