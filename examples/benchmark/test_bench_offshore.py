"""Benchmark an optimizer of yours beside a built-in one, with pytest-benchmark (docs/performance.md).

    pytest examples/benchmark --benchmark-enable -p no:xdist -o addopts="" --benchmark-autosave

Put your optimizer's registered name in the list; it must be installed (an entry point) or
registered in a host of your own (docs/plugins.md, "Trying a plugin before packaging it").
"""

import numpy as np
import pytest

from mtjo_bench import Budget, run_search
from mtjo_bench.framework.registry import get_host

HOST = get_host()


def problem(name, **params):
    cls = HOST.problems.get(name).obj
    # resolve_params turns built-in names ("scenario1") and relative paths into the problem's data
    return cls.from_params(cls.resolve_params(params, None))


def search(optimizer, prob, iterations=20, population=30, seed=1):
    cls = HOST.optimizers.get(optimizer).obj
    agents = range(prob.n_agents)  # one population per UAV
    return run_search(prob, [cls(cls.Params()) for _ in agents], [[] for _ in agents],
                      Budget(iterations=iterations), population,
                      [np.random.default_rng([seed, a]) for a in agents])


@pytest.mark.parametrize("optimizer", ["tjo", "pso"])  # yours beside a baseline, in one run
def test_bench_offshore(benchmark, optimizer):
    benchmark.group = "two UAVs, Scenario 1, N = 30, T = 20"
    prob = problem("offshore_uav", environment="scenario1", fleet="two_uav")
    out = benchmark.pedantic(search, args=(optimizer, prob), rounds=5, warmup_rounds=1)
    assert out.evaluations > 0
