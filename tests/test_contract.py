"""Contract tests: every registered optimizer, preset, strategy and problem passes the
public checks of :mod:`mtjo_bench.testing` (the ones `mtjo-bench check NAME` runs)."""

from __future__ import annotations

import numpy as np
import pytest

from mtjo_bench.framework.config import resolve_experiment
from mtjo_bench.framework.registry import get_host
from mtjo_bench.framework.runs import build_run, expand_runs, execute_run
from mtjo_bench.testing import check_optimizer, check_problem, check_strategy

HOST = get_host()
OPTIMIZERS = HOST.optimizers.names()

SEARCH_CHECKS = {"shape", "bounds", "counting", "determinism", "comparison", "inf/nan", "state"}
PROBLEM_CHECKS = {"shape", "bounds", "counting", "determinism", "comparison", "storable", "optimum"}


def _assert_all_passed(results, expected):
    assert {r.check for r in results} == expected
    failed = [f"{r.check}: {r.detail}" for r in results if not r.passed]
    assert not failed, "\n".join(failed)


@pytest.mark.parametrize("name", OPTIMIZERS)
def test_optimizer_keeps_the_contract(name):
    _assert_all_passed(check_optimizer(name), SEARCH_CHECKS)


@pytest.mark.parametrize("name", HOST.strategies.names())
def test_strategy_keeps_the_contract(name):
    _assert_all_passed(check_strategy(name), SEARCH_CHECKS | {"storable"})


@pytest.mark.parametrize("name", HOST.problems.names())
def test_problem_keeps_the_contract(name):
    _assert_all_passed(check_problem(name), PROBLEM_CHECKS)


def test_execute_run_is_deterministic_through_specs():
    raw = {"name": "d", "runs": 2, "seed": 5, "population": 8, "budget": {"iterations": 4},
           "problem": {"name": "rastrigin", "params": {"dim": 3}},
           "algorithms": [{"label": n, "optimizer": n} for n in OPTIMIZERS]}
    specs = expand_runs(resolve_experiment(raw, host=HOST))
    first = [execute_run(s, HOST) for s in specs]
    again = [execute_run(s, HOST) for s in specs]
    assert all(r.status == "ok" for r in first), [r.error for r in first if r.status != "ok"]
    assert [r.agents[0]["fitness"] for r in first] == [r.agents[0]["fitness"] for r in again]
    problem, *_ = build_run(specs[0], HOST)
    assert problem.dimension() == 3
    assert np.isfinite([r.agents[0]["fitness"] for r in first]).all()
