"""A problem whose bounds leave nothing to search is refused at validation, before any run,
in one line naming the problem, the bad coordinate and the fix."""

from __future__ import annotations

import numpy as np
import pytest

from mtjo_bench import Evaluation, Problem, ProblemParams, hookimpl
from mtjo_bench.framework.config import resolve_experiment
from mtjo_bench.framework.errors import ConfigError
from mtjo_bench.framework.loop import Budget, run_search
from mtjo_bench.framework.registry import build_host, get_host
from mtjo_bench.testing import check_problem

from conftest import small_experiment


class _Boxed(Problem):
    """Sphere on the box ``type(self).box`` (lower, upper), set per test."""

    name = "boxed"
    Params = ProblemParams
    box: tuple = (np.full(3, -1.0), np.full(3, 1.0))

    def bounds(self, agent=0):
        return type(self).box

    def evaluate(self, X, agent=0, team=None):
        f = np.sum(np.asarray(X) ** 2, axis=1)
        return Evaluation(f, np.zeros(len(f)))


class _Plugin:
    @hookimpl
    def mtjo_register_problems(self, registry):
        registry.add(_Boxed)


@pytest.fixture(scope="module")
def host():
    return build_host(plugins=[_Plugin()])


FIX = "every lower bound must be finite and below its upper bound: fix the problem's parameters or " \
      "test_problem_bounds._Boxed.bounds"
BAD = {
    "lower above upper": ((np.array([-1.0, 6.0, -1.0]), np.full(3, 5.0)),
                          "bounds(agent=0): lower[1] = 6, upper[1] = 5 (1 of 3 coordinates like this)"),
    "lower equals upper": ((np.zeros(2), np.array([1.0, 0.0])), "lower[1] = 0, upper[1] = 0 (1 of 2"),
    "not finite": ((np.full(2, -np.inf), np.ones(2)), "lower[0] = -inf, upper[0] = 1 (2 of 2"),
    "NaN": ((np.array([0.0, np.nan]), np.ones(2)), "lower[1] = nan, upper[1] = 1 (1 of 2"),
    "shapes differ": ((np.zeros(2), np.ones(3)), "lower and upper have shapes (2,) and (3,), expected one shape (d,)"),
    "scalars": ((0.0, 1.0), "lower and upper have shapes () and (), expected one shape (d,), d >= 1"),
    "empty": ((np.zeros(0), np.zeros(0)), "have shapes (0,) and (0,)"),
    "not a pair": ((np.zeros(3), np.ones(3), np.ones(3)), "bounds(agent=0) returned tuple, not two arrays"),
    # finite, but the span overflows: every sampled point was infinite and every run failed
    "span overflows": ((np.full(2, -1e308), np.array([1.0, 1e308])),
                       "lower[1] = -1e+308, upper[1] = 1e+308: the span upper - lower overflows to infinity (1 of 2"),
}


@pytest.mark.parametrize("case", BAD)
def test_bad_bounds_are_refused_at_validation(host, monkeypatch, case):
    box, says = BAD[case]
    monkeypatch.setattr(_Boxed, "box", box)
    with pytest.raises(ConfigError) as info:
        resolve_experiment(small_experiment(problem={"name": "boxed"}), source="exp.toml", host=host)
    msg = str(info.value)
    assert msg.startswith("exp.toml: problem 'boxed': bounds(agent=0)"), msg
    assert says in msg and msg.endswith(FIX) and "\n" not in msg, msg
    assert not next(r for r in check_problem("boxed", host=host) if r.check == "bounds").passed


def test_a_label_other_than_the_name_still_names_the_problem(host, monkeypatch):
    monkeypatch.setattr(_Boxed, "box", BAD["lower above upper"][0])
    with pytest.raises(ConfigError, match=r"^exp.toml: problem 'mine': problem 'boxed': bounds\(agent=0\): lower\[1\]"):
        resolve_experiment(small_experiment(problem={"name": "boxed", "label": "mine"}), source="exp.toml", host=host)


def test_a_search_built_by_hand_refuses_them_too(monkeypatch):
    monkeypatch.setattr(_Boxed, "box", BAD["lower equals upper"][0])
    rs = get_host().optimizers.get("random_search").obj
    with pytest.raises(ValueError, match=r"^problem 'boxed': bounds\(agent=0\): lower\[1\] = 0, upper\[1\] = 0"):
        run_search(_Boxed(ProblemParams()), [rs(rs.Params())], [[]], Budget(iterations=2), 5, [np.random.default_rng(0)])


def test_good_bounds_pass(host):
    resolve_experiment(small_experiment(problem={"name": "boxed"}), host=host)
    assert next(r for r in check_problem("boxed", host=host) if r.check == "bounds").passed


@pytest.mark.parametrize("value", [float("nan"), float("inf"), "0", True])
def test_an_optimum_that_is_not_a_finite_number_is_refused_at_validation(host, monkeypatch, value):
    # a NaN optimum was stored with every run: f - f_opt was NaN everywhere, and the IOH export wrote "y": NaN
    monkeypatch.setattr(_Boxed, "optimum", lambda self, agent=0: value)
    with pytest.raises(ConfigError) as info:
        resolve_experiment(small_experiment(problem={"name": "boxed"}), source="exp.toml", host=host)
    assert str(info.value) == (f"exp.toml: problem 'boxed': agent 0: optimum() = {value!r}; a known optimum is a "
                               "finite number, else None: fix the problem's optimum()")
    monkeypatch.setattr(_Boxed, "optimum", lambda self, agent=0: np.float64(0.0))
    resolve_experiment(small_experiment(problem={"name": "boxed"}), source="exp.toml", host=host)


def test_an_optimum_that_raises_is_named_as_optimums_fault(host, monkeypatch):
    # it read "cannot be built from its parameters"
    def broken(self, agent=0):
        raise KeyError("f_opt")

    monkeypatch.setattr(_Boxed, "optimum", broken)
    with pytest.raises(ConfigError) as info:
        resolve_experiment(small_experiment(problem={"name": "boxed"}), source="exp.toml", host=host)
    assert str(info.value) == ("exp.toml: problem 'boxed': agent 0: optimum() raised KeyError: 'f_opt'; fix the "
                               "problem's optimum() (None when the optimum is not known)")
