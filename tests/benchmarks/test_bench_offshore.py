"""Speed of the offshore cost: the compiled kernel against the loop reference.

Run with ``pytest tests/benchmarks/test_bench_offshore.py --benchmark-enable -p no:cacheprovider``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import offshore_reference as ref  # noqa: E402
from _offshore_util import scenario  # noqa: E402

N = 100


def _setup(fleet: str):
    prob = scenario("scenario1", fleet)
    rng = np.random.default_rng(2026)
    lo, hi = prob.bounds(0)
    X = lo + rng.random((N, lo.size)) * (hi - lo)
    team = [lo_j + rng.random(lo_j.size) * (hi_j - lo_j) for lo_j, hi_j in (prob.bounds(j) for j in range(prob.n_agents))]
    return prob, X, team


FLEETS = {"two_uav": "two", "three_uav": "three"}


@pytest.mark.parametrize("fleet", list(FLEETS))
def test_bench_kernel(benchmark, fleet):
    benchmark.group = f"offshore {FLEETS[fleet]}-UAV scenario 1, population 100"
    prob, X, team = _setup(fleet)
    ev = benchmark(prob.evaluate, X, 0, team)
    assert len(ev) == N


@pytest.mark.parametrize("fleet", list(FLEETS))
def test_bench_reference(benchmark, fleet):
    """The loop-based reference on the same population: the speed-up is the ratio of the two."""
    benchmark.group = f"offshore {FLEETS[fleet]}-UAV scenario 1, population 100"
    prob, X, team = _setup(fleet)
    fits = benchmark.pedantic(lambda: [ref.cost(prob, x, 0, team)[1] for x in X], rounds=3, iterations=1)
    ev = prob.evaluate(X, 0, team)
    np.testing.assert_allclose(np.asarray(fits), ev.fitness, rtol=1e-12)


@pytest.mark.parametrize("fleet", ["two_uav", "three_uav"])
@pytest.mark.parametrize("n", [25, 100, 400])
@pytest.mark.benchmark(group="offshore population evaluation against population size")
def test_bench_population_size(benchmark, fleet, n):
    prob = scenario("scenario1", fleet)
    rng = np.random.default_rng(7)
    lo, hi = prob.bounds(1)
    X = lo + rng.random((n, lo.size)) * (hi - lo)
    team = [lo_j + rng.random(lo_j.size) * (hi_j - lo_j) for lo_j, hi_j in (prob.bounds(j) for j in range(prob.n_agents))]
    ev = benchmark(prob.evaluate, X, 1, team)
    assert len(ev) == n
    np.testing.assert_array_equal(ev.fitness, prob.evaluate(X, 1, team).fitness)


@pytest.mark.benchmark(group="offshore one path at a time, two UAVs")
def test_bench_single_path(benchmark):
    """One row per call: the per-call overhead (team lookup, dispatch, Evaluation)."""
    prob, X, team = _setup("two_uav")
    x = X[:1]
    ev = benchmark(prob.evaluate, x, 0, team)
    assert len(ev) == 1


@pytest.mark.benchmark(group="offshore block risks (geometric mutation), population 100")
def test_bench_block_risks(benchmark):
    prob, X, team = _setup("two_uav")
    risks = benchmark(prob.block_risks, X, 0, team)
    assert {k: v.shape for k, v in risks.items()} == {k: (N, prob.params.key_points) for k in risks}


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.benchmark(group="offshore kernel, population 400, serial and parallel rows")
def test_bench_parallel_rows(benchmark, threads):
    """The kernel's rows on one thread and on two (numba prange; the same numbers)."""
    prob = scenario("scenario1", "two_uav")
    rng = np.random.default_rng(11)
    lo, hi = prob.bounds(0)
    X = lo + rng.random((400, lo.size)) * (hi - lo)
    team = [lj + rng.random(lj.size) * (hj - lj) for lj, hj in (prob.bounds(j) for j in range(2))]
    partners = prob._partners(0, team)
    out = benchmark(prob.kernels[0].run, X, *partners, threads)
    np.testing.assert_array_equal(out, prob.kernels[0].run(X, *partners))
