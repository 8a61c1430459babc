"""Cost of scale: one search iteration against the fleet size (2, 3, 5, 8, 12 UAVs).

One iteration evaluates a population of 100 for every UAV against the other UAVs'
current bests: N agents x (own terms + N - 1 partners).  The per-agent time should
grow at most linearly in N (the partner term); the iteration, N times that.

Run with ``pytest tests/benchmarks/test_bench_fleets.py --benchmark-enable -p no:cacheprovider``;
``docs/performance.md`` gives the numbers as ratios to the 2-UAV case of the same run.
"""

from __future__ import annotations

import numpy as np
import pytest

from mtjo_bench.framework.loop import Budget, run_search
from mtjo_bench.plugins.optimizers.tjo import TJO, TJOParams
from mtjo_bench.plugins.problems.offshore import OffshoreUAV

POP = 100
SIZES = [2, 3, 5, 8, 12]


def _problem(n: int) -> OffshoreUAV:
    return OffshoreUAV.from_params(OffshoreUAV.resolve_params({"generate": {"uavs": n, "seed": 1}}))


def _population(prob: OffshoreUAV, seed: int = 0):
    rng = np.random.default_rng(seed)
    X, team = [], []
    for i in range(prob.n_agents):
        lo, hi = prob.bounds(i)
        X.append(lo + rng.random((POP, lo.size)) * (hi - lo))
        team.append(lo + rng.random(lo.size) * (hi - lo))
    return X, team


@pytest.mark.parametrize("n", SIZES)
@pytest.mark.benchmark(group="fleet size: evaluations of one iteration (every UAV, population 100)")
def test_bench_iteration_evaluations(benchmark, n):
    prob = _problem(n)
    X, team = _population(prob)
    prob.evaluate(X[0], 0, team)  # compile outside the timing

    def iteration():
        return [prob.evaluate(X[i], i, team) for i in range(n)]

    out = benchmark(iteration)
    assert len(out) == n and all(len(ev) == POP for ev in out)


@pytest.mark.parametrize("n", SIZES)
@pytest.mark.benchmark(group="fleet size: a TJO run of 5 iterations (every UAV, population 100)")
def test_bench_tjo_iterations(benchmark, n):
    prob = _problem(n)
    prob.evaluate(_population(prob)[0][0], 0, None)

    def run():
        rngs = [np.random.default_rng(s) for s in range(n)]
        return run_search(prob, [TJO(TJOParams()) for _ in range(n)], [[] for _ in range(n)],
                          Budget(iterations=5), POP, rngs)

    out = benchmark.pedantic(run, rounds=3, iterations=1)
    assert out.iterations == 5 and len(out.agents) == n
