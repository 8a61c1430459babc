"""Speed of the search on the offshore problem: optimizer iterations, strategy overhead, runs.

Timed run: ``pytest tests/benchmarks --benchmark-enable -p no:cacheprovider``; the CI
smoke run (``--benchmark-disable``) executes every benchmark once, untimed.  Baseline
and comparison commands are in ``docs/performance.md``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _offshore_util import scenario  # noqa: E402
from mtjo_bench.framework.loop import Budget, Context, _evaluate_initial, _initial_state, run_search  # noqa: E402
from mtjo_bench.framework.optimizer import Evaluated, framework_set  # noqa: E402
from mtjo_bench.framework.registry import Preset, get_host  # noqa: E402

N = 100
OPTIMIZERS = get_host().optimizers.names()
STRATEGIES = get_host().strategies.names()


def _build(name: str, extra: tuple[str, ...] = ()):
    """Optimizer and strategy objects of registry entry ``name`` (a preset expands)."""
    host = get_host()
    obj = host.optimizers.get(name).obj
    strategies = list(extra)
    params: dict = {}
    if isinstance(obj, Preset):
        params = dict(obj.params)
        strategies = [s for s, _ in obj.strategies] + strategies
        obj = host.optimizers.get(obj.optimizer).obj
    strats = [host.strategies.get(s).obj for s in strategies]
    return obj(obj.Params.model_validate(params)), [c(c.Params()) for c in strats]


def _iteration(name: str, extra: tuple[str, ...] = (), fleet: str = "two_uav"):
    """A callable performing one loop iteration (step, evaluate, accept, strategy hooks)
    of agent 0 on Scenario 1 at mid-budget, and the state it advances."""
    prob = scenario("scenario1", fleet)
    opt, strats = _build(name, extra)
    rng = np.random.default_rng(2026)
    team = [lo + rng.random(lo.size) * (hi - lo) for lo, hi in (prob.bounds(j) for j in range(prob.n_agents))]
    st = _initial_state(prob, 0, N, rng)
    ctx = Context(problem=prob, agent=0, state=st, team=team, strategies=strats, rng=rng)
    _evaluate_initial(ctx)
    opt.setup(st, ctx)
    for s in strats:
        s.setup(st, ctx)
    framework_set(st, "t", 50)
    framework_set(st, "progress", 0.5)

    def one() -> int:
        out = opt.step(st, ctx)
        cand = out if isinstance(out, Evaluated) else ctx.evaluate(out)
        ctx.accept(np.arange(st.n), cand, force=opt.selection == "replace")
        for s in strats:
            s.after_update(st, ctx)
        for s in strats:
            s.end_of_iteration(st, ctx)
        stalls = st.ind_stall.base  # as the loop does: the view plugins see is read-only
        stalls += 1
        return ctx.evaluations

    return one, st


@pytest.mark.parametrize("name", OPTIMIZERS)
@pytest.mark.benchmark(group="one iteration, offshore two-UAV scenario 1, N = 100")
def test_bench_iteration(benchmark, name):
    one, st = _iteration(name)
    before = one()
    after = benchmark(one)
    assert after > before  # every optimizer evaluates something each iteration
    assert np.isfinite(st.best_f)


@pytest.mark.parametrize("strategy", ("none",) + tuple(STRATEGIES))
@pytest.mark.benchmark(group="TJO iteration with one MTJO strategy, two-UAV scenario 1, N = 100")
def test_bench_strategy_overhead(benchmark, strategy):
    extra = () if strategy == "none" else (strategy,)
    one, st = _iteration("tjo", extra)
    before = one()
    after = benchmark(one)
    assert after >= before + N  # TJO's own N evaluations at least
    assert np.isfinite(st.best_f)


@pytest.mark.benchmark(group="complete run")
def test_bench_run_mtjo_short(benchmark):
    prob = scenario("scenario1", "two_uav")

    def run():
        agents = [_build("mtjo") for _ in range(prob.n_agents)]
        rngs = [np.random.default_rng(c) for c in np.random.SeedSequence(20260628).spawn(prob.n_agents)]
        return run_search(prob, [a[0] for a in agents], [a[1] for a in agents], Budget(iterations=10), N, rngs)

    out = benchmark.pedantic(run, rounds=3, iterations=1)
    assert out.iterations == 10
    assert np.isfinite(out.total_fitness)
    assert out.total_fitness == run().total_fitness  # same seed, same result
