"""What a strategy hands back to the framework is checked where it enters, and its errors
name the strategy (not the optimizer that asked) and the code that passed the bad value."""

from __future__ import annotations

import numpy as np
import pytest

from mtjo_bench.framework.loop import Budget, run_search
from mtjo_bench.framework.optimizer import Strategy
from mtjo_bench.framework.registry import get_host

from _strategy_util import make_state

HOST = get_host()


def _sphere():
    return HOST.problems.get("sphere").obj.from_params({"dim": 5})


class Centre(Strategy):
    name = "bad_centre"
    requires = frozenset({"guidance"})
    out: object = None

    def guidance_centre(self, state, ctx, centre):
        return type(self).out(centre) if callable(type(self).out) else type(self).out


@pytest.mark.parametrize("out, says", [
    (lambda c: np.full_like(c, np.nan), "strategy 'bad_centre': guidance_centre() returned NaN values"),
    (None, "strategy 'bad_centre': guidance_centre() returned None; it must return an array of shape (5,)"),
    (lambda c: c[:3], "strategy 'bad_centre': guidance_centre() returned shape (3,), expected (5,)"),
])
def test_a_bad_guidance_centre_fails_the_run_naming_the_strategy(monkeypatch, out, says):
    monkeypatch.setattr(Centre, "out", staticmethod(out) if callable(out) else out)
    tjo = HOST.optimizers.get("tjo").obj
    with pytest.raises((ValueError, TypeError)) as info:
        run_search(_sphere(), [tjo(tjo.Params())], [[Centre(Centre.Params())]], Budget(iterations=3), 8,
                   [np.random.default_rng(0)])
    assert str(info.value).startswith(says), str(info.value)
    assert "optimizer 'tjo'" not in str(info.value)


@pytest.mark.parametrize("X, says", [
    (np.zeros((3, 6)), "ctx.evaluate: X has shape (3, 6); this agent's candidates are rows of 5 decision variables"),
    (np.zeros((2, 3, 5)), "ctx.evaluate: X has shape (2, 3, 5)"),
    (np.array([[0.0, np.nan, 0, 0, 0], [0, 0, 0, 0, 0]]), "ctx.evaluate: X has NaN entries in 1 of 2 rows (first: row 0)"),
    ("abc", "ctx.evaluate: X is str, not an array of shape (n, 5)"),
])
def test_a_bad_batch_is_refused_naming_the_calling_code(X, says):
    ctx, _ = make_state(_sphere(), 6)
    before = ctx.evaluations
    with pytest.raises((ValueError, TypeError)) as info:
        ctx.evaluate(X)  # this line is the caller the message names
    msg = str(info.value)
    assert msg.startswith(says) and "called from test_a_bad_batch_is_refused_naming_the_calling_code in " \
        "test_plugin_output_checks.py:" in msg, msg
    assert ctx.evaluations == before  # nothing was evaluated or counted


def test_one_row_may_still_be_given_as_a_vector():
    ctx, _ = make_state(_sphere(), 6)
    before = ctx.evaluations
    ev = ctx.evaluate(np.zeros(5))
    assert ev.X.shape == (1, 5) and np.isfinite(ev.fitness[0]) and ctx.evaluations == before + 1


def test_the_caller_is_looked_up_only_for_an_error(monkeypatch):
    from mtjo_bench.framework import loop

    def slow(*args):  # walking the stack costs 80 us: a run calls ctx.evaluate hundreds of times
        raise AssertionError("_caller() was called for a good batch")

    monkeypatch.setattr(loop, "_caller", slow)
    ctx, _ = make_state(_sphere(), 6)
    ctx.evaluate(np.zeros((3, 5)))


def test_a_nan_initial_population_is_the_problems_fault():
    from mtjo_bench.framework.loop import _initial_state

    problem = _sphere()

    def nan_rows(n, agent, rng):
        X = np.zeros((n, 5))
        X[2, 1] = np.nan
        return X

    problem.initial_population = nan_rows
    with pytest.raises(ValueError, match=r"^problem 'sphere': initial_population returned NaN positions in 1 of 6 "):
        _initial_state(problem, 0, 6, np.random.default_rng(0))


class _NegativeWhereX0Positive:
    """A sphere whose rows with x0 > 0 report violation -5 (a constraint g <= 0 returned as is)."""

    def __init__(self, inner, value=-5.0, returns=None):
        self.inner, self.value, self.returns = inner, value, returns

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def evaluate(self, X, agent=0, team=None):
        ev = self.inner.evaluate(X, agent, team)
        if self.returns is not None:
            return self.returns(ev)
        return type(ev)(ev.fitness, np.where(X[:, 0] > 0, self.value, 0.0), {})


def test_negative_violations_fail_the_run_naming_the_problem():
    rs = HOST.optimizers.get("random_search").obj
    with pytest.raises(ValueError) as info:
        run_search(_NegativeWhereX0Positive(_sphere()), [rs(rs.Params())], [[]], Budget(iterations=3), 8,
                   [np.random.default_rng(0)])
    msg = str(info.value)
    assert msg.startswith("problem 'sphere': evaluate() returned negative violations in "), msg
    assert "of 8 rows (first: row " in msg and ", -5); a violation is >= 0, 0 meaning feasible" in msg, msg


def test_a_fitness_of_minus_inf_fails_the_run_naming_the_problem():
    rs = HOST.optimizers.get("random_search").obj
    prob = _NegativeWhereX0Positive(_sphere(), returns=lambda ev: type(ev)(
        np.where(np.arange(len(ev)) == 3, -np.inf, ev.fitness), ev.violation, {}))
    with pytest.raises(ValueError) as info:
        run_search(prob, [rs(rs.Params())], [[]], Budget(iterations=3), 8, [np.random.default_rng(0)])
    msg = str(info.value)
    assert msg.startswith("problem 'sphere': evaluate() returned a fitness of -inf in 1 of 8 rows (first: row 3); "), msg
    assert "or +inf for a row that cannot be scored" in msg, msg


def test_a_problem_returning_no_evaluation_is_named():
    rs = HOST.optimizers.get("random_search").obj
    prob = _NegativeWhereX0Positive(_sphere(), returns=lambda ev: (ev.fitness, ev.violation))
    with pytest.raises(TypeError, match=r"^problem 'sphere': evaluate\(\) returned tuple; it must return an "
                                        r"Evaluation\(fitness, violation, components\) of 8 rows$"):
        run_search(prob, [rs(rs.Params())], [[]], Budget(iterations=3), 8, [np.random.default_rng(0)])


def test_zero_and_nan_violations_are_still_accepted():
    """NaN counts as +inf (Evaluation does that), -0.0 is not negative: neither is refused."""
    rs = HOST.optimizers.get("random_search").obj
    for value in (-0.0, np.nan):
        out = run_search(_NegativeWhereX0Positive(_sphere(), value=value), [rs(rs.Params())], [[]],
                         Budget(iterations=3), 8, [np.random.default_rng(0)])
        assert out.iterations == 3


def test_a_component_that_is_not_numbers_is_named():
    from mtjo_bench.framework.problem import Evaluation

    with pytest.raises(TypeError, match=r"^Evaluation component 'sq' is not an array of numbers \(float\(\) argument"):
        Evaluation(np.zeros(2), np.zeros(2), {"length": np.ones(2), "sq": [object(), object()]})


def test_a_component_of_the_wrong_length_is_blamed_on_the_problem():
    """A component with one value where there are n rows fails the run under the problem's name,
    as a wrong fitness shape does (the message starts with "Evaluation", which the loop names)."""
    rs = HOST.optimizers.get("random_search").obj
    short = _NegativeWhereX0Positive(_sphere(), returns=lambda ev: type(ev)(ev.fitness, ev.violation,
                                                                             {"cost": ev.fitness[:1]}))
    with pytest.raises(ValueError) as info:
        run_search(short, [rs(rs.Params())], [[]], Budget(iterations=3), 8, [np.random.default_rng(0)])
    msg = str(info.value)
    assert msg.startswith("problem 'sphere': evaluate(): Evaluation component 'cost' has shape (1,), expected (8,)"), msg


@pytest.mark.parametrize("value, kind", [(True, "booleans"), ("0.5", "strings"), (0.5 + 1j, "complex numbers")])
def test_positions_that_are_not_real_numbers_fail_the_run_naming_the_optimizer(value, kind):
    from mtjo_bench.framework.optimizer import Optimizer

    class Odd(Optimizer):
        name = "odd"

        def step(self, state, ctx):
            return np.full(state.X.shape, value)

    with pytest.raises(TypeError) as info:
        run_search(_sphere(), [Odd(Odd.Params())], [[]], Budget(iterations=3), 6, [np.random.default_rng(0)])
    msg = str(info.value)
    assert msg.startswith(f"optimizer 'odd' (iteration 1): step() returned {kind}, not real numbers"), msg


@pytest.mark.parametrize("fitness, kind", [(["1.5", "2"], "strings"), ([1 + 2j, 3.0], "complex numbers")])
def test_an_evaluation_of_strings_or_complex_numbers_is_refused(fitness, kind):
    from mtjo_bench.framework.problem import Evaluation

    with pytest.raises(TypeError, match=rf"^Evaluation.fitness holds {kind}; give real numbers, one per row$"):
        Evaluation(np.asarray(fitness), np.zeros(2))
    Evaluation(np.zeros(2), np.array([True, False]))  # a boolean violation (1 = violated) is a number


def test_positions_from_array_likes_convert_and_a_ragged_list_is_named():
    from mtjo_bench.framework.loop import _returned_array

    class Tensorish:  # a torch- or tf-like object: its dtype is not numpy's
        dtype = "float32"

        def __array__(self, dtype=None, copy=None):
            return np.ones((2, 3))

    assert _returned_array("optimizer 'x': step()", Tensorish(), (2, 3), "m", "w").sum() == 6.0
    assert _returned_array("optimizer 'x': step()", [np.float64(1.0)] * 3, (3,), "m", "w").tolist() == [1.0] * 3
    with pytest.raises(TypeError, match=r"^optimizer 'x': step\(\) returned list, not an array of shape \(2, 3\)"):
        _returned_array("optimizer 'x': step()", [[1.0, 2.0, 3.0], [1.0, 2.0]], (2, 3), "m", "w")
    with pytest.raises(TypeError, match=r"^optimizer 'x': step\(\) returned booleans, not real numbers"):
        _returned_array("optimizer 'x': step()", np.array([True, 1.0], dtype=object), (2,), "m", "w")


# ---------------------------------------------------------------- an optimizer's own Evaluated
from mtjo_bench.framework.optimizer import Evaluated, Optimizer  # noqa: E402
from mtjo_bench.framework.problem import Evaluation  # noqa: E402


class Returning(Optimizer):
    """step() hands back an Evaluated built by ``make(state, ctx)``."""

    name = "returning"
    make: object = None

    def step(self, state, ctx):
        return type(self).make(state, ctx)


def _made_up(state, ctx):  # values nobody computed
    return Evaluated(state.X.copy(), Evaluation(np.zeros(state.n), np.zeros(state.n), {}), np.ones(state.n, bool))


def _moved(state, ctx):  # evaluated, then moved outside the bounds
    ev = ctx.evaluate(state.lower + state.rng.random(state.X.shape) * state.span)
    return Evaluated(ev.X + 10 * state.span, Evaluation(ev.fitness, ev.violation, {}), ev.evaluated)


def _kept_and_evaluated(state, ctx):  # half new (evaluated here), half the population's own rows
    ev = ctx.evaluate(state.lower + state.rng.random(state.X.shape) * state.span)
    keep = np.arange(state.n) % 2 == 0
    current = Evaluated(state.X.copy(), Evaluation(state.fitness.copy(), state.violation.copy(), {}),
                        np.ones(state.n, bool))
    return ev.where(~keep, current)


def _nothing(state, ctx):  # never evaluates: an evaluation budget would never be spent
    return Evaluated(state.X.copy(), Evaluation(state.fitness.copy(), state.violation.copy(), {}),
                     np.zeros(state.n, bool))


@pytest.mark.parametrize("make, says", [
    (_made_up, "row 0 is marked evaluated, but its fitness or violation is not one ctx.evaluate() gave"),
    (_moved, "row 0 is marked evaluated, but its position is not one ctx.evaluate() gave"),
])
def test_an_evaluated_that_ctx_evaluate_did_not_give_fails_the_run(monkeypatch, make, says):
    # made-up values were stored as the run's history (best 0.0 where the re-scored best was 15818),
    # moved positions as its best (outside the bounds)
    monkeypatch.setattr(Returning, "make", staticmethod(make))
    with pytest.raises(ValueError) as info:
        run_search(_sphere(), [Returning(Returning.Params())], [[]], Budget(iterations=3), 6,
                   [np.random.default_rng(0)])
    msg = str(info.value)
    assert msg.startswith("optimizer 'returning': step() (iteration 1): got an Evaluated whose ") and says in msg


def test_an_evaluated_of_new_and_kept_rows_is_accepted(monkeypatch):
    monkeypatch.setattr(Returning, "make", staticmethod(_kept_and_evaluated))
    out = run_search(_sphere(), [Returning(Returning.Params())], [[]], Budget(iterations=4), 6,
                     [np.random.default_rng(0)])
    assert out.iterations == 4 and out.evaluations == 6 * 5


def test_an_optimizer_that_never_evaluates_fails_instead_of_looping_forever(monkeypatch):
    from mtjo_bench.framework.loop import IDLE_LIMIT

    monkeypatch.setattr(Returning, "make", staticmethod(_nothing))
    with pytest.raises(ValueError) as info:
        run_search(_sphere(), [Returning(Returning.Params())], [[]], Budget(evaluations=100), 6,
                   [np.random.default_rng(0)])
    assert f"no point was evaluated in {IDLE_LIMIT:,} iterations in a row (step() and the strategies)" in str(info.value)
    out = run_search(_sphere(), [Returning(Returning.Params())], [[]], Budget(iterations=5), 6,
                     [np.random.default_rng(0)])  # an iteration budget ends it anyway: nothing to refuse
    assert out.iterations == 5 and out.evaluations == 6


def _clipped_then_evaluated(state, ctx):  # its own clipping, then the batch as ctx.evaluate gave it
    X = np.clip(state.X + state.rng.standard_normal(state.X.shape), state.lower, state.upper)
    ev = ctx.evaluate(X)
    return Evaluated(X, Evaluation(ev.fitness, ev.violation, {}), ev.evaluated)


def test_reflect_leaves_rows_inside_the_bounds_as_they_are(monkeypatch):
    # the modulo moved a point inside the bounds by an ulp, and the check then refused the optimizer's own rows
    monkeypatch.setattr(Returning, "make", staticmethod(_clipped_then_evaluated))
    out = run_search(_sphere(), [Returning(Returning.Params())], [[]], Budget(iterations=5), 6,
                     [np.random.default_rng(0)], bound_handling="reflect")
    assert out.iterations == 5
    from _strategy_util import make_state

    ctx, _ = make_state(_sphere(), 6)
    ctx.bound_handling = "reflect"
    inside = np.array([[0.1, -4.9, 3.3, 99.99, -100.0]])
    assert np.array_equal(ctx.repair(inside), inside)
    assert np.allclose(ctx.repair(np.array([[101.0, 0.1, 0.0, 0.0, -102.0]])), [[99.0, 0.1, 0.0, 0.0, -98.0]])


class OnePoint(Strategy):
    """Evaluates one point per iteration in end_of_iteration and offers it."""

    name = "one_point"

    def end_of_iteration(self, state, ctx):
        ctx.accept(np.array([0]), ctx.evaluate(state.best_x[None, :] * 0.5))


class Faking(Strategy):
    """Offers a made-up row through ctx.accept."""

    name = "faking"

    def end_of_iteration(self, state, ctx):
        ctx.accept(np.array([0]), Evaluated(state.X[:1].copy(), Evaluation(np.array([-1.0]), np.zeros(1), {}),
                                            np.ones(1, bool)))


def test_the_idle_guard_counts_the_strategies_evaluations_and_accept_checks_its_rows(monkeypatch):
    monkeypatch.setattr(Returning, "make", staticmethod(_nothing))  # the optimizer itself evaluates nothing
    out = run_search(_sphere(), [Returning(Returning.Params())], [[OnePoint(OnePoint.Params())]],
                     Budget(evaluations=1500), 6, [np.random.default_rng(0)])
    assert out.evaluations == 1500 and out.iterations == 1494  # the strategy spends it, one point at a time
    with pytest.raises(ValueError) as info:  # made-up values through ctx.accept reached the bests and history
        run_search(_sphere(), [Returning(Returning.Params())], [[Faking(Faking.Params())]], Budget(iterations=3), 6,
                   [np.random.default_rng(0)])
    assert str(info.value).startswith("ctx.accept() (iteration 1): got an Evaluated whose row 0 is marked "
                                      "evaluated, but its fitness or violation is not one"), str(info.value)
