"""mtjo_bench.testing catches the faults it names: each broken plugin fails its check only."""

from __future__ import annotations

import re

import numpy as np
import pytest

from mtjo_bench import (Evaluation, Optimizer, OptimizerParams, Problem, ProblemParams, Strategy, StrategyParams,
                        hookimpl)
from mtjo_bench.framework.errors import ConfigError, PluginError
from mtjo_bench.framework.registry import build_host
from mtjo_bench.testing import assert_plugin, check_optimizer, check_plugin, check_problem


class _Greedy(Optimizer):
    """Samples around the best (a correct optimizer)."""

    name = "ok_opt"
    Params = OptimizerParams

    def step(self, state, ctx):
        return state.best_x + 0.1 * state.span * state.rng.normal(size=state.X.shape)


class _Unseeded(_Greedy):
    """Draws from a generator it makes itself: not reproducible under a seed."""

    name = "unseeded_opt"

    def step(self, state, ctx):
        return state.best_x + 0.1 * state.span * np.random.default_rng().normal(size=state.X.shape)


class _Frozen(_Greedy):
    """Ignores the generator and the population: proposes one fixed point, so every seed ends alike."""

    name = "frozen_opt"

    def step(self, state, ctx):
        return np.full(state.X.shape, 0.5)


class _Crashing(_Greedy):
    """Fails in its update rule."""

    name = "crashing_opt"

    def step(self, state, ctx):
        raise RuntimeError("boom")


class _Exiting(_Greedy):
    """Calls sys.exit() in its update rule."""

    name = "exiting_opt"

    def step(self, state, ctx):
        raise SystemExit(3)


class _OwnBase(BaseException):
    """A plugin's own BaseException."""


class _RaisingBase(_Greedy):
    name = "raising_base_opt"

    def step(self, state, ctx):
        raise _OwnBase("stop")


class _SwitchParams(OptimizerParams):
    broken: bool = False


class _Switch(_Greedy):
    """Correct at its defaults; ``broken = true`` proposes NaN."""

    name = "switch_opt"
    Params = _SwitchParams

    def step(self, state, ctx):
        if self.params.broken:
            return np.full(state.X.shape, np.nan)
        return super().step(state, ctx)


class _P(ProblemParams):
    dim: int = 4


class _Unvectorized(Problem):
    """Scores a batch by its first row only: wrong as soon as n > 1."""

    name = "unvectorized"
    Params = _P

    def bounds(self, agent=0):
        return np.full(self.params.dim, -1.0), np.full(self.params.dim, 1.0)

    def evaluate(self, X, agent=0, team=None):
        X = np.asarray(X)
        f = np.full(len(X), float(np.sum(X[0] ** 2)))
        return Evaluation(f, np.zeros(len(X)))


class _NegativeViolation(_Unvectorized):
    name = "negative_violation"

    def evaluate(self, X, agent=0, team=None):
        X = np.asarray(X)
        f = np.sum(X ** 2, axis=1)
        return Evaluation(f, -np.ones(len(X)))


class _MinusInf(_Unvectorized):
    name = "minus_inf"

    def evaluate(self, X, agent=0, team=None):
        f = np.sum(np.asarray(X) ** 2, axis=1)
        return Evaluation(np.where(np.asarray(X)[:, 0] < 0, -np.inf, f), np.zeros(len(f)))


class _AllNaN(_Unvectorized):
    name = "all_nan"

    def evaluate(self, X, agent=0, team=None):
        return Evaluation(np.full(len(X), np.nan), np.zeros(len(X)))


class _DeathPenalty(_Unvectorized):
    """+inf wherever infeasible (sum(x) < 1.9 on [-1, 1]^2: almost every random row), its violation apart."""
    name = "death_penalty"

    def evaluate(self, X, agent=0, team=None):
        v = np.maximum(1.9 - np.asarray(X).sum(axis=1), 0.0)
        return Evaluation(np.where(v > 0, np.inf, np.sum(np.asarray(X) ** 2, axis=1)), v)


class _Pocket(_AllNaN):
    """NaN everywhere but in a small pocket round the origin, where initial_population() starts."""
    name = "pocket"

    def evaluate(self, X, agent=0, team=None):
        X = np.asarray(X)
        r = np.sum(X ** 2, axis=1)
        return Evaluation(np.where(r < 1e-4, r, np.nan), np.zeros(len(X)))

    def initial_population(self, n, agent, rng):
        return rng.uniform(-1e-3, 1e-3, (n, self.params.dim))


class _HalfNaN(_Unvectorized):
    name = "half_nan"

    def evaluate(self, X, agent=0, team=None):
        f = np.sum(np.asarray(X) ** 2, axis=1)
        return Evaluation(np.where(np.arange(len(f)) % 2 == 0, np.nan, f), np.zeros(len(f)))


class _ObjectStats(Strategy):
    """Records a value no results store can hold."""

    name = "object_stats"

    def end_of_iteration(self, state, ctx):
        self.stats["handle"] = object()


class _ArrayStats(Strategy):
    """Records what the store converts (a short array, a string)."""

    name = "array_stats"

    def end_of_iteration(self, state, ctx):
        self.stats["recent"] = np.array([state.best_f, state.best_f])
        self.stats["mode"] = "fast"


class _Silent(Strategy):
    """Records stats only when stalled for 1000 iterations: never, in a check."""

    name = "silent_stats"

    def end_of_iteration(self, state, ctx):
        if state.stall > 1000:
            self.stats["late"] = 1.0


class _StalledStats(Strategy):
    """Records an unstorable value only once the best has stalled for 5 iterations."""

    name = "stalled_stats"

    def end_of_iteration(self, state, ctx):
        if state.stall >= 5:
            self.stats["when"] = {1, 2}


class _SwitchStatsParams(StrategyParams):
    broken: bool = False


class _SwitchStats(Strategy):
    """Records a storable counter at its defaults; ``broken = true`` records a value no store can hold."""

    name = "switch_stats"
    Params = _SwitchStatsParams

    def end_of_iteration(self, state, ctx):
        self.stats["seen"] = object() if self.params.broken else 1.0


class _Described(_Unvectorized):
    """A correct problem whose describe() returns ``type(self).summary``."""

    name = "described"
    summary: object = None

    def evaluate(self, X, agent=0, team=None):
        f = np.sum(np.asarray(X) ** 2, axis=1)
        return Evaluation(f, np.zeros(len(X)))

    def describe(self, team):
        return type(self).summary


class _WrongOptimum(_Described):
    """The sphere (minimum 0 at the origin) claiming an optimum of ``type(self).f_opt``."""

    name = "wrong_optimum"
    f_opt: float = 5.0

    def describe(self, team):
        return {}

    def optimum(self, agent=0):
        return type(self).f_opt


class _ConstrainedWrongOptimum(_Described):
    """The sphere in 10-D subject to ``sum(x) >= 30`` (optimum 90 at x = 3), claiming ``type(self).f_opt``.

    Its fitness leaves the violation out (no penalty), as a constrained problem with its
    violation reported apart does: under the fitness rule a search ends at the origin,
    infeasible, and random points are almost never feasible."""

    name = "constrained_wrong_optimum"
    f_opt: float = 100.0

    def bounds(self, agent=0):
        return np.full(10, -5.0), np.full(10, 5.0)

    def evaluate(self, X, agent=0, team=None):
        X = np.asarray(X, dtype=float)
        return Evaluation(np.sum(X * X, axis=1), np.maximum(30.0 - X.sum(axis=1), 0.0))

    def describe(self, team):
        return {}

    def optimum(self, agent=0):
        return type(self).f_opt


class _Plugin:
    @hookimpl
    def mtjo_register_optimizers(self, registry):
        for cls in (_Greedy, _Unseeded, _Frozen, _Crashing, _Exiting, _RaisingBase, _Switch):
            registry.add(cls)

    @hookimpl
    def mtjo_register_strategies(self, registry):
        for cls in (_ObjectStats, _ArrayStats, _Silent, _StalledStats, _SwitchStats):
            registry.add(cls)

    @hookimpl
    def mtjo_register_problems(self, registry):
        for cls in (_Unvectorized, _NegativeViolation, _Described, _MinusInf, _HalfNaN, _AllNaN, _DeathPenalty, _Pocket,
                    _WrongOptimum,
                    _ConstrainedWrongOptimum):
            registry.add(cls)


@pytest.fixture(scope="module")
def host():
    return build_host(plugins=[_Plugin()])


def _verdicts(results):
    return {r.check: r.passed for r in results}


def test_a_correct_optimizer_passes_everything(host):
    results = check_optimizer("ok_opt", host)
    assert all(r.passed for r in results), [r for r in results if not r.passed]
    assert_plugin("ok_opt", host)


def test_unseeded_randomness_fails_determinism_only(host):
    v = _verdicts(check_optimizer("unseeded_opt", host))
    assert v.pop("determinism") is False
    assert all(v.values()), v


def test_an_ignored_generator_fails_determinism(host):
    results = {r.check: r for r in check_optimizer("frozen_opt", host)}
    assert not results["determinism"].passed
    assert "seeds 99 and 100 gave the same best point" in results["determinism"].detail


def test_a_crashing_rule_fails_with_its_cause(host):
    results = check_optimizer("crashing_opt", host)
    assert results and not any(r.passed for r in results)
    assert all("RuntimeError: boom" in r.detail for r in results)
    with pytest.raises(AssertionError, match="7 of 8 contract checks failed"):  # its defaults are fine
        assert_plugin("crashing_opt", host)


def test_a_sys_exit_in_a_plugin_is_a_failed_check_not_the_end_of_check(host):
    # `mtjo-bench check` exited 3, silently
    results = check_optimizer("exiting_opt", host)
    failed = [r for r in results if not r.passed]
    assert failed and all(r.detail == "raised SystemExit: 3" for r in failed)
    failed = [r for r in check_optimizer("raising_base_opt", host) if not r.passed]  # a traceback before
    assert failed and all(r.detail.startswith("raised ") and r.detail.endswith("_OwnBase: stop") for r in failed)


def test_an_optimizer_is_checked_with_the_params_given(host):
    # the params were once dropped for optimizers: a broken setting passed every check
    assert all(r.passed for r in check_plugin("switch_opt", host))
    broken = [r for r in check_plugin("switch_opt", host, params={"broken": True}) if r.check != "defaults"]
    assert broken and not any(r.passed for r in broken)
    with pytest.raises(AssertionError, match="contract checks failed"):
        assert_plugin("switch_opt", host, params={"broken": True})
    with pytest.raises(ConfigError, match=r"^params: bogus: unknown key"):
        check_plugin("switch_opt", host, params={"bogus": 1})


def test_a_strategy_is_checked_with_the_params_given(host):
    with pytest.raises(ConfigError, match=r"^params: stall_trigger: .*Legal range"):
        check_plugin("gqi", params={"stall_trigger": -1})
    assert _verdicts(check_plugin("switch_stats", host))["storable"] is True
    assert _verdicts(check_plugin("switch_stats", host, params={"broken": True}))["storable"] is False


def test_an_unvectorized_problem_fails_determinism(host):
    v = _verdicts(check_problem("unvectorized", host=host))
    assert v["determinism"] is False and v["shape"] is True and v["bounds"] is True


def test_minus_inf_fails_the_comparison_check_and_unscorable_rows_are_counted(host):
    verdicts = {r.check: r for r in check_problem("minus_inf", host=host)}
    assert not verdicts["comparison"].passed and "a fitness of -inf" in verdicts["comparison"].detail
    nan = {r.check: r for r in check_problem("half_nan", host=host)}["comparison"]
    assert nan.passed and nan.detail.endswith("25 of 50 random rows unscorable (+inf, NaN included)"), nan.detail
    # NaN on every row passed all checks ("50 of 50 random rows unscorable"); its runs were stored as ok
    blind = {r.check: r for r in check_problem("all_nan", host=host)}["comparison"]
    assert not blind.passed and "every one of 50 random rows is unscorable" in blind.detail, blind.detail
    # a death penalty is ranked by its violations, and a problem scorable where initial_population() starts
    # has a start: both pass (they failed, "no comparison can rank them")
    for name in ("death_penalty", "pocket"):
        res = {r.check: r for r in check_problem(name, host=host)}["comparison"]
        assert res.passed and "of 50 random rows unscorable" in res.detail, (name, res.detail)


def test_a_problem_whose_optimum_is_above_what_it_scores_fails_the_optimum_check(host, monkeypatch):
    # 7 of 7 checks passed; show then printed best - f_opt = -4.99994
    (res,) = [r for r in check_problem("wrong_optimum", host=host) if r.check == "optimum"]
    assert not res.passed and "optimum() = 5, but a feasible point scores" in res.detail, res.detail
    monkeypatch.setattr(_WrongOptimum, "f_opt", 0.0)
    (res,) = [r for r in check_problem("wrong_optimum", host=host) if r.check == "optimum"]
    assert res.passed, res.detail


def test_the_optimum_check_searches_for_feasible_points_of_a_constrained_problem(host, monkeypatch):
    """An optimum above the constrained minimum fails the check although the problem's fitness
    ignores its violation (the search of the check ran under the fitness rule, ended
    infeasible and the check passed); the true optimum passes."""
    (res,) = [r for r in check_problem("constrained_wrong_optimum", host=host) if r.check == "optimum"]
    assert not res.passed and "optimum() = 100, but a feasible point scores" in res.detail, res.detail
    monkeypatch.setattr(_ConstrainedWrongOptimum, "f_opt", 90.0)
    (res,) = [r for r in check_problem("constrained_wrong_optimum", host=host) if r.check == "optimum"]
    assert res.passed, res.detail


def test_negative_violations_fail_the_comparison_check(host):
    assert _verdicts(check_problem("negative_violation", host=host))["comparison"] is False


def test_unknown_name_lists_the_registered_ones(host):
    with pytest.raises(PluginError, match=r"no optimizer, strategy, problem or reporter is called 'tj0' "
                                          r"\(did you mean 'tjo'\?\)"):
        check_plugin("tj0", host)


def test_a_reporter_has_no_checks(host):
    assert check_plugin("markdown", host) == []
    with pytest.raises(AssertionError, match="no contract checks"):
        assert_plugin("markdown", host)


def test_strategy_stats_a_run_could_not_store_fail_the_storable_check(host):
    from mtjo_bench.testing import check_strategy

    bad = {r.check: r for r in check_strategy("object_stats", host)}
    assert not bad["storable"].passed and "stats['handle']" in bad["storable"].detail
    assert all(r.passed for c, r in bad.items() if c != "storable")
    good = {r.check: r for r in check_strategy("array_stats", host)}
    assert good["storable"].passed and "['mode', 'recent']" in good["storable"].detail


def test_a_strategy_that_recorded_nothing_leaves_storable_not_exercised(host, capsys):
    from mtjo_bench.testing import check_strategy

    r = {r.check: r for r in check_strategy("silent_stats", host)}["storable"]
    assert (r.verdict, r.passed, r.exercised) == ("not exercised", True, False)
    assert r.detail.startswith("no stats recorded in 8 iterations on a sphere and 30 on a plateau")
    assert_plugin("silent_stats", host)  # not a failure


def test_stats_recorded_only_when_stalled_are_checked_on_a_plateau(host):
    from mtjo_bench.testing import check_strategy

    r = {r.check: r for r in check_strategy("stalled_stats", host)}["storable"]
    assert r.verdict == "FAIL" and "stats['when']" in r.detail


@pytest.mark.parametrize("summary, says", [
    (None, "describe(): returned NoneType, expected a dict"),
    ([1, 2, 3], "describe(): returned list, expected a dict"),
    ({"tags": {1, 2}}, "describe()['tags']: value of type builtins.set cannot be stored"),
])
def test_a_describe_no_run_could_store_fails_the_storable_check(host, monkeypatch, summary, says):
    monkeypatch.setattr(_Described, "summary", summary)
    r = {r.check: r for r in check_problem("described", host=host)}
    assert not r["storable"].passed and says in r["storable"].detail, r["storable"].detail
    assert all(v.passed for k, v in r.items() if k != "storable")


def test_a_storable_describe_passes(host, monkeypatch):
    monkeypatch.setattr(_Described, "summary", {"length": np.float64(2.0), "ok": [True]})
    assert {r.check: r for r in check_problem("described", host=host)}["storable"].verdict == "pass"


def test_check_prints_a_check_not_exercised_apart_and_exits_0(host, monkeypatch):
    from mtjo_bench.framework import cli

    from _inproc import cli_here

    monkeypatch.setattr(cli, "_host", lambda: host)
    out = cli_here("check", "silent_stats", "--width", "200")
    assert out.returncode == 0, out.stdout + out.stderr
    assert re.search(r"│ storable\s+│ not exercised │ no stats recorded", out.stdout), out.stdout
    assert "silent_stats: 8 of 9 checks passed; not exercised: storable (neither passed nor failed)" in out.stdout


def test_a_preset_and_a_reporter_with_params_are_one_line():
    # a preset has no Params of its own: bad params failed every check with the same error, 7 times
    with pytest.raises(ConfigError, match=r"^params: bogus: unknown key; allowed keys here: adjust_threshold"):
        check_plugin("mtjo", params={"bogus": 1})
    assert all(r.passed for r in check_plugin("mtjo", params={"schedule": "text"}) if r.verdict != "not exercised")
    with pytest.raises(ConfigError, match=r"^params: 'full' is a reporter; reporters have no contract checks"):
        check_plugin("full", params={"x": 1})
