"""The built-in problems, each through the registry: optimum, a value by hand, bounds.

The hand values are computed with scalar Python loops from the formulas in
docs/problems.md, sharing no code with ``plugins/problems/test_functions.py``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from _offshore_util import SCEN
from mtjo_bench.framework.registry import get_host

HOST = get_host()
POINT = [0.5, -1.25, 2.0]


def _build(name: str, **params):
    cls = HOST.problems.get(name).obj
    # the textbook forms (values by hand below); the default instances are shifted
    return cls.from_params(cls.resolve_params({"dim": 3, "shift": False, **params}, None))


def _value(name: str, x) -> float:
    return float(_build(name).evaluate(np.asarray([x], dtype=float)).fitness[0])


def _check(name: str, optimum, by_hand: float, bounds: tuple[float, float], atol: float = 0.0):
    p = _build(name)
    lo, hi = p.bounds()
    assert lo.tolist() == [bounds[0]] * 3 and hi.tolist() == [bounds[1]] * 3
    assert _value(name, optimum) == pytest.approx(0.0, abs=max(atol, 1e-300))
    assert _value(name, POINT) == pytest.approx(by_hand, rel=1e-12)
    ev = p.evaluate(np.tile(POINT, (4, 1)))
    assert ev.fitness.shape == (4,) and np.all(ev.violation == 0)


def test_sphere_value_optimum_and_bounds():
    _check("sphere", [0.0] * 3, sum(x * x for x in POINT), (-100.0, 100.0))


def test_rastrigin_value_optimum_and_bounds():
    want = 10 * 3 + sum(x * x - 10 * math.cos(2 * math.pi * x) for x in POINT)
    _check("rastrigin", [0.0] * 3, want, (-5.12, 5.12))


def test_rosenbrock_value_optimum_and_bounds():
    want = sum(100 * (POINT[i + 1] - POINT[i] ** 2) ** 2 + (1 - POINT[i]) ** 2 for i in range(2))
    _check("rosenbrock", [1.0] * 3, want, (-30.0, 30.0))


def test_ackley_value_optimum_and_bounds():
    s1 = math.sqrt(sum(x * x for x in POINT) / 3)
    s2 = sum(math.cos(2 * math.pi * x) for x in POINT) / 3
    want = -20 * math.exp(-0.2 * s1) - math.exp(s2) + 20 + math.e
    _check("ackley", [0.0] * 3, want, (-32.768, 32.768), atol=1e-15)


def test_griewank_value_optimum_and_bounds():
    prod = 1.0
    for i, x in enumerate(POINT, start=1):
        prod *= math.cos(x / math.sqrt(i))
    want = 1 + sum(x * x for x in POINT) / 4000 - prod
    _check("griewank", [0.0] * 3, want, (-600.0, 600.0))


def test_schwefel_value_optimum_and_bounds():
    want = 418.9828872724338 * 3 - sum(x * math.sin(math.sqrt(abs(x))) for x in POINT)
    _check("schwefel", [420.968746] * 3, want, (-500.0, 500.0), atol=1e-9)


def test_test_function_bounds_can_be_overridden():
    p = _build("sphere", lower=-2.0, upper=3.0)
    assert p.bounds()[0].tolist() == [-2.0] * 3 and p.bounds()[1].tolist() == [3.0] * 3


def test_offshore_uav_from_the_registry_scores_a_fleet():
    cls = HOST.problems.get("offshore_uav").obj
    p = cls.from_params(cls.resolve_params(
        {"environment": "env/scenario1.toml", "fleet": "fleet/two_uav.toml"}, SCEN))
    assert p.n_agents == 2
    rng = np.random.default_rng(0)
    team = [lo + rng.random(lo.shape) * (hi - lo) for lo, hi in (p.bounds(a) for a in range(2))]
    for agent in range(2):
        lo, hi = p.bounds(agent)
        X = lo + rng.random((5, lo.shape[0])) * (hi - lo)
        ev = p.evaluate(X, agent=agent, team=team)
        assert ev.fitness.shape == (5,) and ev.violation.shape == (5,)
        assert np.all(ev.fitness > 0) and np.all(ev.violation >= 0)
        assert p.block_info(agent) is not None


def test_a_problem_whose_dimension_disagrees_with_its_bounds_is_refused_at_validation_and_evaluate_errors_name_it():
    # it was accepted and every run stored ok; a mismatched Evaluation failed runs without naming the problem
    import numpy as np
    import pytest

    from mtjo_bench.framework.config import resolve_experiment
    from mtjo_bench.framework.errors import ConfigError
    from mtjo_bench.framework.hookspec import hookimpl
    from mtjo_bench.framework.loop import Budget, run_search
    from mtjo_bench.framework.problem import Evaluation, Problem, ProblemParams
    from mtjo_bench.framework.registry import build_host

    class Off(Problem):
        name = "off_by_one"
        Params = ProblemParams
        short = False

        def bounds(self, agent=0):
            return np.full(4, -1.0), np.full(4, 1.0)

        def dimension(self, agent=0):
            return 3

        def evaluate(self, X, agent=0, team=None):
            f = np.sum(np.asarray(X) ** 2, axis=1)
            return Evaluation(f[:-1] if type(self).short else f, np.zeros(len(X)))

    class Plugin:
        @hookimpl
        def mtjo_register_problems(self, registry):
            registry.add(Off)

    host = build_host(plugins=[Plugin()])
    raw = {"name": "d", "runs": 1, "seed": 1, "population": 6, "budget": {"iterations": 2},
           "problem": {"name": "off_by_one"}, "algorithms": [{"label": "RS", "optimizer": "random_search"}]}
    with pytest.raises(ConfigError, match=r"^<config>: problem 'off_by_one': agent 0: dimension\(\) = 3 but its "
                                          r"bounds have 4 entries"):  # the problem named once
        resolve_experiment(raw, host=host)
    Off.short = True
    rs = host.optimizers.get("random_search").obj
    try:
        with pytest.raises(ValueError, match=r"^problem 'off_by_one': evaluate\(\): Evaluation"):
            run_search(Off(Off.Params()), [rs(rs.Params())], [[]], Budget(iterations=2), 6, [np.random.default_rng(0)])
    finally:
        Off.short = False
