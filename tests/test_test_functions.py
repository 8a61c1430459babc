"""Built-in test functions: seeded instances move the optimum off the centre."""

from __future__ import annotations

import numpy as np
import pytest

from mtjo_bench.framework.config import resolve_experiment
from mtjo_bench.framework.errors import ConfigError
from mtjo_bench.framework.hookspec import hookimpl
from mtjo_bench.framework.loop import Budget, run_search
from mtjo_bench.framework.optimizer import Optimizer
from mtjo_bench.framework.registry import get_host

from _optimizer_helpers import optimizer
from conftest import small_experiment

NAMES = ("sphere", "rastrigin", "rosenbrock", "ackley", "griewank", "schwefel")


def _problem(name, **params):
    return get_host().problems.get(name).obj.from_params({"dim": 6, **params})


@pytest.mark.parametrize(("name", "rotate"), [(n, r) for n in NAMES for r in (False, True)
                                               if not (n == "schwefel" and r)])  # not offered rotated
def test_the_optimum_of_every_instance_is_where_it_says_with_value_zero(name, rotate):
    for instance in (1, 2, 3):
        p = _problem(name, instance=instance, rotate=rotate)
        x = p.optimum_x()
        lo, hi = p.bounds()
        assert np.all((x > lo) & (x < hi))
        assert p.optimum() == 0.0
        assert abs(float(p.evaluate(x[None, :]).fitness[0])) < 1e-9
        # a nearby point is worse: the optimum is a minimum, not an artefact
        rng = np.random.default_rng(instance)
        near = x + 1e-3 * (hi - lo) * rng.standard_normal((20, x.size))
        assert np.all(p.evaluate(np.clip(near, lo, hi)).fitness > 1e-12)


@pytest.mark.parametrize("name", NAMES)
def test_instances_differ_and_are_reproducible(name):
    a, b, a2 = _problem(name, instance=1), _problem(name, instance=2), _problem(name, instance=1)
    assert not np.allclose(a.optimum_x(), b.optimum_x())
    np.testing.assert_array_equal(a.optimum_x(), a2.optimum_x())
    # the centre of the box is not the optimum of a default instance
    lo, hi = a.bounds()
    centre = (lo + hi) / 2
    assert float(a.evaluate(centre[None, :]).fitness[0]) > 1e-3


def test_unshifted_form_needs_the_explicit_switch():
    p = _problem("sphere", shift=False)
    np.testing.assert_array_equal(p.optimum_x(), np.zeros(6))
    assert _problem("rosenbrock", shift=False).optimum_x().tolist() == [1.0] * 6


class Centre(Optimizer):
    """A rule that proposes the centre of the box, every row, every iteration."""

    name = "centre"

    def step(self, state, ctx):
        return np.tile((state.lower + state.upper) / 2, (state.n, 1))


class _Plugin:
    @hookimpl
    def mtjo_register_optimizers(self, registry):
        registry.add(Centre)


@pytest.mark.parametrize("name", ["sphere", "rastrigin", "ackley", "griewank"])
def test_a_rule_returning_the_centre_no_longer_wins(name):
    """Rule: on the unshifted form the centre rule reaches 0 (to 1e-12) and beats PSO's best of 3 seeds;
    on the default (shifted) instances it is worse than PSO's worst of the 3 seeds."""

    def final(opt, prob, seed):
        out = run_search(prob, [opt], [[]], Budget(iterations=60), 20, [np.random.default_rng(seed)])
        return out.agents[0].fitness

    centre = Centre(Centre.Params())
    unshifted, shifted = _problem(name, shift=False), _problem(name)
    pso_unshifted = [final(optimizer("pso"), unshifted, s) for s in (1, 2, 3)]
    pso_shifted = [final(optimizer("pso"), shifted, s) for s in (1, 2, 3)]
    assert final(centre, unshifted, 1) < 1e-12 < min(pso_unshifted)
    assert final(centre, shifted, 1) > max(pso_shifted)


def _with_problems(problems):
    raw = small_experiment(problems=problems)
    del raw["problem"]
    return raw


def test_instances_and_dimensions_expand_into_problems():
    raw = _with_problems([{"name": "rastrigin", "params": {"instance": [1, 2, 3], "dim": [2, 5]}}])
    exp = resolve_experiment(raw, host=get_host())
    assert [p.label for p in exp.problems] == [
        f"rastrigin[instance={i},dim={d}]" for i in (1, 2, 3) for d in (2, 5)]
    assert exp.problems[-1].params["instance"] == 3 and exp.problems[-1].params["dim"] == 5


def test_bad_instance_and_rotated_schwefel_are_one_line_errors():
    with pytest.raises(ConfigError) as e:
        resolve_experiment(small_experiment(problem={"name": "sphere", "params": {"instance": 0}}), host=get_host())
    assert "problem.params.instance" in str(e.value) and "got 0" in str(e.value)
    with pytest.raises(ConfigError) as e:
        resolve_experiment(small_experiment(problem={"name": "schwefel", "params": {"rotate": True}}), host=get_host())
    msg = str(e.value)
    assert "\n" not in msg and "rotate" in msg and "Set rotate = false" in msg
    with pytest.raises(ConfigError) as e:
        resolve_experiment(_with_problems([{"name": "sphere", "params": {"instance": []}}]), host=get_host())
    assert "problems[0].params.instance: an empty list" in str(e.value)


def test_rosenbrock_in_one_dimension_is_refused_not_a_constant_zero():
    # its sum runs over neighbouring pairs: in 1-D it is 0 everywhere, which read as every run at the optimum
    with pytest.raises(ConfigError) as e:
        resolve_experiment(_with_problems([{"name": "rosenbrock", "params": {"dim": [1, 3]}}]), host=get_host())
    assert str(e.value).endswith("dim: rosenbrock is defined for at least 2 variables (in fewer it is constant); "
                                 "got dim = 1. Set dim >= 2")
    exp = resolve_experiment(_with_problems([{"name": "rosenbrock", "params": {"dim": 2}}, {"name": "sphere",
                                                                                          "params": {"dim": 1}}]),
                             host=get_host())
    assert [p.params["dim"] for p in exp.problems] == [2, 1]


def test_bounds_whose_span_overflows_are_refused_as_a_parameter():
    with pytest.raises(ConfigError) as e:
        resolve_experiment(_with_problems([{"name": "sphere", "params": {"lower": -1e308, "upper": 1e308}}]),
                           host=get_host())
    assert "upper - lower (1e+308 - -1e+308) overflows to infinity; give bounds less than about 1.8e308 apart" \
        in str(e.value)
