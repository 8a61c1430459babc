"""The project's WOA against mealpy's WOA on the same single-UAV offshore objective.

Both minimise the fitness of Eq. 37 of one UAV over Scenario 1 (``+inf`` below the
terrain is replaced by 1e12 for mealpy, which wants finite numbers) with the same
population and iterations on one core.  mealpy scores one row per objective call,
the project a whole population per call: the figure is the ratio of the two medians.
mealpy is not a dependency; the benchmarks skip when it is not installed
(``pip install mealpy`` into a scratch environment to run them).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _offshore_util import inline  # noqa: E402
from mtjo_bench.framework.loop import Budget, run_search  # noqa: E402
from mtjo_bench.framework.registry import get_host  # noqa: E402

mealpy = pytest.importorskip("mealpy")

N, T = 50, 50
GROUP = f"single-UAV Scenario 1 objective, WOA, N = {N}, T = {T}"


def _problem():
    raw = Path(__file__).resolve().parents[2] / "scenarios" / "env" / "scenario1.toml"
    import tomllib

    env = tomllib.loads(raw.read_text(encoding="utf-8"))
    return inline(env, {"uavs": [{"start": [6, 34, 2], "goal": [90, 70, 5]}]})


def test_bench_project_woa(benchmark):
    benchmark.group = GROUP
    prob = _problem()
    cls = get_host().optimizers.get("woa").obj

    def run():
        return run_search(prob, [cls(cls.Params())], [[]], Budget(iterations=T), N, [np.random.default_rng(1)])

    out = benchmark.pedantic(run, rounds=5, iterations=1, warmup_rounds=1)
    assert out.evaluations == N * (T + 1)


def test_bench_mealpy_woa(benchmark):
    benchmark.group = GROUP
    from mealpy import WOA, FloatVar

    prob = _problem()
    lo, hi = prob.bounds(0)
    calls = [0]

    def objective(x):
        calls[0] += 1
        f = float(prob.evaluate(np.asarray(x, dtype=float)[None, :]).fitness[0])
        return f if np.isfinite(f) else 1e12

    spec = {"obj_func": objective, "bounds": FloatVar(lb=lo.tolist(), ub=hi.tolist()), "minmax": "min",
            "log_to": None}

    def run():
        calls[0] = 0
        model = WOA.OriginalWOA(epoch=T, pop_size=N)
        return model.solve(spec, seed=1)

    best = benchmark.pedantic(run, rounds=3, iterations=1)
    assert calls[0] >= N * T  # one objective call per row
    assert np.isfinite(best.target.fitness)
