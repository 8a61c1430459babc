"""A search stepped by hand, one iteration at a time as from a notebook, gives run_search's numbers."""

from __future__ import annotations

import numpy as np
import pytest

from mtjo_bench.framework.config import resolve_experiment
from mtjo_bench.framework.loop import Budget, Search, run_search
from mtjo_bench.framework.registry import get_host
from mtjo_bench.framework.runconfig import ComparisonRule, EpsilonLevel
from mtjo_bench.framework.runs import build_run, expand_runs

from _offshore_util import SCEN

HOST = get_host()

CASES = {
    # two coupled UAVs, TJO with all three strategies, an evaluation budget that cuts a batch
    "offshore-mtjo-feasibility-first": {
        "problem": {"name": "offshore_uav",
                    "params": {"environment": "env/scenario1.toml", "fleet": "fleet/two_uav.toml"}},
        "optimizer": "mtjo", "budget": {"evaluations": 12 + 6 * 12 + 5},
        "comparison": "feasibility_first", "bound_handling": "reflect"},
    # the epsilon level changes every iteration; the state holds the level in force
    "offshore-tjo-epsilon": {
        "problem": {"name": "offshore_uav",
                    "params": {"environment": "env/scenario1.toml", "fleet": "fleet/two_uav.toml"}},
        "optimizer": "tjo", "budget": {"iterations": 8}, "comparison": "epsilon", "bound_handling": "clip"},
    # HHO returns Evaluated batches (its dives are evaluated inside step)
    "sphere-hho-iterations": {
        "problem": {"name": "sphere", "params": {"dim": 6}}, "optimizer": "hho",
        "budget": {"iterations": 9}, "comparison": "fitness", "bound_handling": "clip"},
}


def _spec(case: str):
    c = CASES[case]
    raw = {"name": "step", "runs": 1, "seed": 5, "population": 12, "budget": c["budget"],
           "comparison": c["comparison"], "bound_handling": c["bound_handling"], "problem": c["problem"],
           "algorithms": [{"label": "A", "optimizer": c["optimizer"]}]}
    return expand_runs(resolve_experiment(raw, host=HOST, base_dir=SCEN))[0]


def _search(spec) -> Search:
    problem, optimizers, strategies, rngs = build_run(spec, HOST)
    cfg = spec.config
    return Search(problem=problem, optimizers=optimizers, strategies=strategies, budget=cfg.budget,
                  population=cfg.algorithm.population, rngs=rngs, comparison=cfg.comparison,
                  bound_handling=cfg.bound_handling)


@pytest.mark.parametrize("case", list(CASES))
def test_stepping_by_hand_gives_the_numbers_of_run_search(case):
    spec = _spec(case)
    problem, optimizers, strategies, rngs = build_run(spec, HOST)
    cfg = spec.config
    driven = run_search(problem, optimizers, strategies, cfg.budget, cfg.algorithm.population, rngs,
                        comparison=cfg.comparison, bound_handling=cfg.bound_handling)

    # the notebook: set up, look, step, look, ... , take the result
    search = _search(spec)
    search.setup()
    assert search.t == 0 and len(search.states) == problem.n_agents
    seen = [[st.best_f for st in search.states]]
    while search.step():
        seen.append([st.best_f for st in search.states])
        assert search.t == len(seen) - 1
    assert search.done and not search.step()  # nothing happens once the budget is spent
    stepped = search.result()

    assert stepped.iterations == driven.iterations == search.t
    assert stepped.summary == driven.summary
    for a, b in zip(stepped.agents, driven.agents):
        np.testing.assert_array_equal(a.best_x, b.best_x)
        assert (a.fitness, a.violation, a.components, a.evaluations, a.strategy_stats) == \
               (b.fitness, b.violation, b.components, b.evaluations, b.strategy_stats)
        np.testing.assert_array_equal(a.history, b.history)
    # what was looked at between steps is the best-so-far the history records
    for i, agent in enumerate(stepped.agents):
        np.testing.assert_array_equal([s[i] for s in seen], agent.history[:, 2])


def test_an_evaluation_budget_cut_stops_the_search_after_that_iteration():
    spec = _spec("offshore-mtjo-feasibility-first")
    search = _search(spec)
    search.setup()
    while search.step():
        pass
    limit = spec.config.budget.evaluations
    assert all(c.evaluations == limit for c in search.contexts)
    assert search.active_agents() == []


def test_step_before_setup_and_setup_twice_are_errors():
    search = _search(_spec("sphere-hho-iterations"))
    with pytest.raises(RuntimeError, match=r"call Search.setup\(\) first"):
        search.step()
    search.setup()
    with pytest.raises(RuntimeError, match="already called"):
        search.setup()


def test_search_takes_keywords_only_and_checks_one_optimizer_per_agent():
    problem = HOST.problems.get("sphere").obj.from_params({"dim": 3})
    rs = HOST.optimizers.get("random_search").obj
    with pytest.raises(TypeError):
        Search(problem, [rs(rs.Params())], [[]], Budget(iterations=1), 5, [np.random.default_rng(0)])  # type: ignore[misc]
    with pytest.raises(ValueError, match="one optimizer, strategy list and rng per agent"):
        Search(problem=problem, optimizers=[rs(rs.Params())] * 2, strategies=[[]], budget=Budget(iterations=1),
               population=5, rngs=[np.random.default_rng(0)])


def test_comparison_rule_is_typed_and_named():
    problem = HOST.problems.get("sphere").obj.from_params({"dim": 3})
    rs = HOST.optimizers.get("random_search").obj
    search = Search(problem=problem, optimizers=[rs(rs.Params())], strategies=[[]], budget=Budget(iterations=1),
                    population=5, rngs=[np.random.default_rng(0)], comparison="feasibility_first")
    assert search.comparison == ComparisonRule("feasibility_first")
    with pytest.raises(ValueError, match="comparison = 'deb': unknown rule; use one of fitness, feasibility_first, epsilon"):
        ComparisonRule("deb")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="current level"):  # epsilon compares through its level only
        ComparisonRule("epsilon").ranking(np.zeros(2), np.zeros(2))
    assert ComparisonRule("epsilon").comparator(0.5) == EpsilonLevel(0.5)
