"""The example package's problem (``examples/plugin-example/mtjo_example_problem.py``),
loaded from its file into a host of its own: its formulas and its contract, without
installing the package (the slow ``test_readme_plugin_example_installs_lists_and_runs``
installs it into a throw-away venv)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from mtjo_bench.framework.registry import build_host
from mtjo_bench.testing import check_plugin

PATH = Path(__file__).resolve().parents[1] / "examples" / "plugin-example" / "mtjo_example_problem.py"


@pytest.fixture(scope="module")
def module():
    spec = importlib.util.spec_from_file_location("mtjo_example_problem_under_test", PATH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_literature_design_weighs_the_stated_optimum_and_only_just_meets_two_constraints(module):
    problem = module.SpringDesign(module.SpringParams())
    best = np.array([[0.05168906090955597, 0.35671773563252457, 11.288965995906668]])
    ev = problem.evaluate(best)
    assert ev.fitness[0] == pytest.approx(problem.optimum(), rel=1e-11)
    assert ev.violation[0] < 1e-12  # deflection and shear stress active, the other two slack
    assert ev.components["surge_frequency"][0] == ev.components["outer_diameter"][0] == 0.0


def test_a_broken_design_is_infeasible_and_the_penalty_enters_its_fitness(module):
    thin = np.array([[0.05, 0.25, 2.0]])  # too stiff: the minimum deflection is not reached
    free = module.SpringDesign(module.SpringParams()).evaluate(thin)
    penalised = module.SpringDesign(module.SpringParams(penalty=1e3)).evaluate(thin)
    assert free.components["deflection"][0] > 0.9 and free.violation[0] > 0.9
    assert free.fitness[0] == pytest.approx(4.0 * 0.25 * 0.05 ** 2)  # the weight alone
    assert penalised.fitness[0] == pytest.approx(free.fitness[0] + 1e3 * free.violation[0])


def test_a_wire_as_thick_as_the_coil_is_infinitely_infeasible_not_nan(module):
    ev = module.SpringDesign(module.SpringParams()).evaluate(np.array([[0.5, 0.5, 5.0]]))
    assert ev.violation[0] == np.inf and not np.isnan(ev.fitness).any()


def test_the_example_problem_passes_every_contract_check(module):
    from mtjo_bench.plugins import optimizers, problems, reporters, strategies

    host = build_host(entry_points=False, plugins=[problems, optimizers, strategies, reporters, module])
    results = check_plugin("spring_design", host)
    assert results and all(r.passed for r in results), [(r.check, r.detail) for r in results if not r.passed]
    assert {r.check for r in results} >= {"bounds", "shape", "determinism", "comparison", "counting", "storable"}
