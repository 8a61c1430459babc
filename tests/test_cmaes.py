"""The ``cmaes`` plugin against pycma run directly, and its counting and bounds."""

from __future__ import annotations

import math

import cma
import ioh
import numpy as np
import pytest
from scipy import stats

from mtjo_bench.framework.config import resolve_experiment
from mtjo_bench.framework.registry import get_host
from mtjo_bench.framework.loop import Budget, run_search
from mtjo_bench.framework.runs import build_run, execute_run, expand_runs
from mtjo_bench.plugins.optimizers.cmaes import CMAES
from mtjo_bench.framework.problem import Evaluation, Problem

FUNCTION, INSTANCE, DIM, POP, GENERATIONS, SIGMA0 = 10, 3, 5, 10, 60, 0.2
BUDGET = POP * (1 + GENERATIONS)  # the initial sample plus 60 full generations
SEED = 7


def _experiment(runs: int, budget: int = BUDGET, **alg) -> dict:
    return {
        "name": "cmaes_vs_pycma", "runs": runs, "seed": SEED, "population": POP,
        "budget": {"evaluations": budget},
        "problem": {"name": "bbob", "params": {"function": FUNCTION, "instance": INSTANCE, "dim": DIM}},
        "algorithms": [{"label": "CMA-ES", "optimizer": "cmaes", "params": {"sigma0": SIGMA0, **alg}}],
    }


def _pycma_directly(run_index: int) -> float:
    """The same protocol written against pycma and ioh only: final f - f_opt."""
    f = ioh.get_problem(FUNCTION, INSTANCE, DIM, ioh.ProblemClass.BBOB)
    lo, hi = np.full(DIM, -5.0), np.full(DIM, 5.0)
    ss = np.random.SeedSequence(SEED, spawn_key=(run_index,))
    rng = np.random.default_rng(ss.spawn(1)[0])
    X0 = lo + rng.random((POP, DIM)) * (hi - lo)
    y0 = np.asarray(f(X0))
    best = float(y0.min())
    es = cma.CMAEvolutionStrategy(
        X0[int(np.argmin(y0))].tolist(), SIGMA0,
        {"popsize": POP, "bounds": [lo.tolist(), hi.tolist()], "CMA_stds": (hi - lo).tolist(),
         "randn": lambda *shape: rng.standard_normal(shape), "seed": math.nan,
         "maxfevals": math.inf, "maxiter": math.inf, "verbose": -9, "verb_log": 0, "verb_disp": 0},
    )
    evaluations = POP
    while evaluations < BUDGET:
        assert not es.stop(), "a restart would make the comparison unfair; shorten the budget"
        X = es.ask()
        y = np.asarray(f(np.asarray(X)))
        evaluations += len(X)
        es.tell(X, y.tolist())
        best = min(best, float(y.min()))
    return best - f.optimum.y


def test_cmaes_plugin_matches_pycma_run_directly():
    """10 seeds, same budget and population: equal streams give equal results.

    Decision rule (fixed before the numbers): the per-seed final errors must be equal
    to 1e-9 relative, and a two-sided Mann-Whitney U test of the two samples must not
    be significant at 0.01.
    """
    exp = resolve_experiment(_experiment(10), host=get_host())
    results = [execute_run(spec, get_host()) for spec in expand_runs(exp)]
    assert all(r.status == "ok" for r in results), [r.error for r in results]
    assert all(r.evaluations == BUDGET for r in results)
    plugin = np.array([r.agents[0]["fitness"] - r.agents[0]["optimum"] for r in results])
    direct = np.array([_pycma_directly(r.spec.run_index) for r in results])
    np.testing.assert_allclose(plugin, direct, rtol=1e-9, atol=1e-12)
    assert stats.mannwhitneyu(plugin, direct, alternative="two-sided").pvalue > 0.01
    # the seeds differ, so the runs must too (no stream shared by accident)
    assert len(set(np.round(plugin, 12))) == len(plugin)


def test_cmaes_counts_every_evaluation_and_stays_in_bounds():
    # a budget that cuts the last generation: 10 + 7 * 10 + 3
    budget = 83
    raw = _experiment(2, budget=budget)
    raw["problem"] = {"name": "sphere", "params": {"dim": 3, "lower": 1.0, "upper": 2.0}}
    results = [execute_run(s, get_host()) for s in expand_runs(resolve_experiment(raw, host=get_host()))]
    for r in results:
        assert r.status == "ok", r.error
        assert r.evaluations == budget
        x = np.asarray(r.agents[0]["best_x"])
        assert np.all((x >= 1.0) & (x <= 2.0))
        evals = [row[1] for row in r.histories[0]]
        assert evals[-1] == budget and evals[0] == POP


@pytest.mark.parametrize("restarts", [True, False])
def test_cmaes_restarts_only_when_asked(restarts):
    # sphere 2-D reaches pycma's tolerances well within this budget, so a stop fires
    raw = _experiment(1, budget=6000, restarts=restarts)
    raw["problem"] = {"name": "bbob", "params": {"function": 1, "instance": 1, "dim": 2}}
    (spec,) = expand_runs(resolve_experiment(raw, host=get_host()))
    seen = {}

    class Recording(CMAES):
        def step(self, state, ctx):
            out = super().step(state, ctx)
            seen["restarts"] = state.memory["cmaes_restarts"]
            return out

    problem, optimizers, strategies, rngs = build_run(spec, get_host())
    out = run_search(problem, [Recording(optimizers[0].params)], strategies, Budget(evaluations=6000), POP, rngs)
    assert out.evaluations == 6000
    assert (seen["restarts"] > 0) == restarts


@pytest.mark.parametrize("comparison", ["feasibility_first", "epsilon"])
def test_cmaes_told_ranks_is_not_stopped_by_function_value_criteria(comparison):
    """Ranks put 0 at the top of every generation; pycma's tolfunhist would then stop
    CMA-ES after 10 generations and the restart would throw the search away.  Under the
    rules that tell ranks it must run as long as the search distribution has not collapsed,
    and end as close to the optimum as under ``fitness``."""
    raw = _experiment(1, budget=POP * 41)
    raw["comparison"] = comparison
    (spec,) = expand_runs(resolve_experiment(raw, host=get_host()))
    seen = {"restarts": [], "stop": []}

    class Recording(CMAES):
        def step(self, state, ctx):
            seen["stop"].append(dict(state.memory["cmaes"].stop()))
            out = super().step(state, ctx)
            seen["restarts"].append(state.memory["cmaes_restarts"])
            return out

    problem, optimizers, strategies, rngs = build_run(spec, get_host())
    run_search(problem, [Recording(optimizers[0].params)], strategies, Budget(evaluations=POP * 41), POP, rngs)
    assert len(seen["restarts"]) == 40
    assert seen["restarts"][-1] == 0, [s for s in seen["stop"] if s]
    assert not any(seen["stop"])
    # on an unconstrained problem ranks and values order every generation alike, and
    # with the criteria off neither search stops: both runs end at the same point
    ranked = execute_run(spec, get_host())
    raw["comparison"] = "fitness"
    (spec_f,) = expand_runs(resolve_experiment(raw, host=get_host()))
    by_fitness = execute_run(spec_f, get_host())
    assert ranked.status == by_fitness.status == "ok"
    assert ranked.agents[0]["best_x"] == by_fitness.agents[0]["best_x"]


def test_told_values_keep_the_best_real_and_push_infinite_rows_above_the_worst():
    from mtjo_bench.plugins.optimizers.cmaes import told_values

    f = np.array([3.0, np.inf, 1.0, np.inf, 2.0])
    v = np.array([0.0, 0.5, 0.0, 0.2, 0.0])
    told = told_values(f, v, "fitness", ranks=False)
    assert told[[0, 2, 4]].tolist() == [3.0, 1.0, 2.0]
    assert np.all(np.isfinite(told)) and told[[1, 3]].min() > 3.0
    assert np.argsort(told).tolist() == [2, 4, 0, 1, 3]  # infinite rows in the rule's (stable) order
    ranks = told_values(f, v, "feasibility_first", ranks=True)
    assert sorted(ranks.tolist()) == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert ranks[2] == 0.0 and ranks[0] == 2.0  # feasible rows first, by fitness; then by violation
    assert ranks[3] < ranks[1]
    none_finite = told_values(np.full(3, np.inf), np.array([0.3, 0.1, 0.2]), "fitness", ranks=False)
    assert sorted(none_finite.tolist()) == [0.0, 1.0, 2.0]  # no finite value: ranks


def test_cmaes_runs_in_one_dimension():
    # pycma's per-coordinate scales failed in 1-D (IndexError in _stds_into_limits): 3 of 4 runs failed
    raw = {"name": "cma_1d", "runs": 4, "seed": 1, "population": 10, "budget": {"evaluations": 1500},
           "problem": {"name": "sphere", "params": {"dim": 1}},
           "algorithms": [{"label": "CMA-ES", "optimizer": "cmaes"}]}
    results = [execute_run(spec, get_host()) for spec in expand_runs(resolve_experiment(raw, host=get_host()))]
    assert all(r.status == "ok" for r in results), [r.error[-300:] for r in results]
    gaps = [r.agents[0]["fitness"] - r.agents[0]["optimum"] for r in results]
    assert all(r.evaluations == 1500 for r in results) and max(gaps) < 1e-8, gaps


class _FarBox(Problem):
    """sum |x - c| / 1e150 over a box of +-1e156 (finite everywhere), c = 3e155 in every coordinate."""

    name = "far_box"

    def __init__(self, dim: int) -> None:
        self.dim = dim

    def bounds(self, agent=0):
        return np.full(self.dim, -1e156), np.full(self.dim, 1e156)

    def evaluate(self, X, agent=0, team=None):
        return Evaluation(np.abs(np.asarray(X) - 3e155).sum(axis=1) / 1e150, np.zeros(len(X)))


@pytest.mark.parametrize("dim", [1, 2])
def test_cmaes_searches_a_box_near_the_float_limit_in_unit_coordinates(dim):
    # bounds of +-1e156: pycma's bound transform overflowed and every run failed on infinite candidates
    problem = _FarBox(dim)
    for seed in range(3):
        out = run_search(problem, [CMAES(CMAES.Params())], [[]], Budget(evaluations=600), 10,
                         [np.random.default_rng(seed)])
        first = out.agents[0].history[0, 2]  # the initial population's best
        x = out.agents[0].best_x
        assert np.all(np.abs(x) <= 1e156) and out.agents[0].fitness < first * 1e-3, (first, out.agents[0].fitness)
